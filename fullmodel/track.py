"""Tracks: centre lines with widths, curvature along arc length (eq. 50), closed or open.

Sources: CSV files in the TUMFTM racetrack-database format (``# x_m,y_m,w_tr_right_m,
w_tr_left_m``, closed circuits stored without repeating the first point) or plain ``x,y`` or
``x,y,width`` CSV; fastest-lap's circuit XML files (:mod:`fullmodel.fastest_lap`); and the
built-in tracks of :data:`BUILTIN_TRACKS`. Four real circuits from
TUMFTM/racetrack-database (LGPL-3.0; map data (c) OpenStreetMap contributors; the files ship
unchanged in ``fullmodel/data/tracks`` with their licence note):

``norisring``         Norisring, 2.3 km
``catalunya``         Circuit de Barcelona-Catalunya, 4.65 km
``monza``             Monza, 5.8 km
``nuerburgring``      Nuerburgring GP circuit, 5.1 km (the circuit of the paper, section IV-D;
                      the paper's exact layout and its 88 s lap are not known)

and tracks designed by the project:

``chicane-circuit``   3.6 km closed circuit with slow, medium and fast corners
``chicane-short``     a 0.5 km closed loop for tests and the demo
``skidpad``           a circle, radius 25 m (``skidpad:R`` for radius R in metres)
``straight``          an open straight of 500 m (``straight:L`` for length L)

The centre line is smoothed with a cubic smoothing spline (periodic for closed tracks) and
resampled at equal arc length. Curvature is eq. (50) on the spline: C = (x' y'' - x'' y') /
(x'^2 + y'^2)^(3/2), positive for left turns. Widths are measured from the centre line to the
left and right edges [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np
from scipy import interpolate

from fullmodel.errors import ChicaneError, UnknownNameError, close_matches_hint

__all__ = [
    "Track",
    "TrackError",
    "load_track",
    "BUILTIN_TRACKS",
    "CIRCUIT_FILES",
    "track_from_points",
]


class TrackError(ChicaneError, ValueError):
    """A track file or track definition is invalid."""


@dataclass(frozen=True)
class Track:
    """A smoothed, resampled track. Arrays are on the nodes ``s`` (arc length [m]); for a closed
    track the node at ``length`` is the first node again and is not repeated."""

    name: str
    closed: bool
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    width_left: np.ndarray
    width_right: np.ndarray
    length: float
    source: str = ""
    _spline: tuple = field(default=None, repr=False, compare=False)
    # (nodes, values): a curvature given at the nodes (a fastest-lap track, whose own solver
    # interpolates it linearly), used instead of the spline's; nodes include the closing one
    _curvature_nodes: tuple = field(default=None, repr=False, compare=False)

    def _wrap(self, s):
        s = np.asarray(s, dtype=float)
        return np.mod(s, self.length) if self.closed else np.clip(s, 0.0, self.length)

    def _eval(self, s, der=0):
        tck, u_of_s = self._spline
        u = u_of_s(self._wrap(s))
        return interpolate.splev(u, tck, der=der)

    def curvature_at(self, s) -> np.ndarray:
        """Curvature [1/m] at arc length ``s`` (eq. 50 on the smoothing spline, or linear
        between the nodes of a track given with its curvature)."""
        if self._curvature_nodes is not None:
            nodes, values = self._curvature_nodes
            return np.interp(self._wrap(s), nodes, values)
        tck, u_of_s = self._spline
        u = u_of_s(self._wrap(s))
        dx, dy = interpolate.splev(u, tck, der=1)
        ddx, ddy = interpolate.splev(u, tck, der=2)
        return (dx * ddy - ddx * dy) / np.power(dx * dx + dy * dy, 1.5)

    def position_at(self, s) -> tuple[np.ndarray, np.ndarray]:
        x, y = self._eval(s)
        return np.asarray(x), np.asarray(y)

    def heading_at(self, s) -> np.ndarray:
        dx, dy = self._eval(s, der=1)
        return np.arctan2(dy, dx)

    def width_at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) widths [m] at ``s`` (linear between nodes)."""
        s = self._wrap(s)
        if self.closed:
            nodes = np.append(self.s, self.length)
            left = np.append(self.width_left, self.width_left[0])
            right = np.append(self.width_right, self.width_right[0])
        else:
            nodes, left, right = self.s, self.width_left, self.width_right
        return np.interp(s, nodes, left), np.interp(s, nodes, right)

    def to_global(self, s, n) -> tuple[np.ndarray, np.ndarray]:
        """Global x, y of the point at lateral offset ``n`` (left positive) from ``s``."""
        x, y = self.position_at(s)
        h = self.heading_at(s)
        return x - np.sin(h) * n, y + np.cos(h) * n

    def mesh(self, spacing: float, *, grade_start: bool = False) -> np.ndarray:
        """Arc-length nodes of a mesh with about ``spacing`` metres; includes the end.

        ``grade_start``: start with intervals of 0.05 m doubling up to ``spacing`` (a standing
        start: dt/ds = 1/v is steep at low speed, and a coarse first interval would misjudge
        the time spent there).
        """
        if not spacing > 0:
            raise TrackError(f"mesh spacing = {spacing!r} m: must be > 0")
        if not grade_start:
            n = max(int(round(self.length / spacing)), 4)
            return np.linspace(0.0, self.length, n + 1)
        head = [0.0]
        step = 0.05
        while head[-1] + step < spacing and head[-1] + step < self.length / 4:
            head.append(head[-1] + step)
            step *= 2.0
        rest = self.length - head[-1]
        n = max(int(round(rest / spacing)), 2)
        return np.concatenate([head[:-1], np.linspace(head[-1], self.length, n + 1)])


def _fail(what: str) -> TrackError:
    return TrackError(what)


def track_from_points(
    x,
    y,
    width_left,
    width_right,
    *,
    name: str = "track",
    closed: bool = True,
    smoothing: float = 0.3,
    spacing: float = 2.0,
    source: str = "",
    line_of=None,
    vehicle_half_width: float = 0.0,
) -> Track:
    """Validate points and widths, smooth, resample and compute curvature.

    ``smoothing``: allowed RMS deviation of the spline from the points [m]; ``line_of(i)`` maps a
    point index to a file line for messages.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    wl, wr = np.asarray(width_left, dtype=float), np.asarray(width_right, dtype=float)
    where = line_of or (lambda i: f"point {i}")
    for label, arr in (("x", x), ("y", y), ("left width", wl), ("right width", wr)):
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise _fail(f"{name}: {where(i)}: {label} = {arr[i]} is not a finite number")
    if len(x) < 6:
        raise _fail(f"{name}: {len(x)} points; a track needs at least 6")
    for label, arr in (("left width", wl), ("right width", wr)):
        if (arr <= 0).any():
            i = int(np.flatnonzero(arr <= 0)[0])
            raise _fail(f"{name}: {where(i)}: {label} = {arr[i]:g} m must be > 0")
    step = np.hypot(np.diff(x), np.diff(y))
    if closed:
        step = np.append(step, math.hypot(x[0] - x[-1], y[0] - y[-1]))
    if (step < 1e-6).any():
        i = int(np.flatnonzero(step < 1e-6)[0])
        raise _fail(f"{name}: {where((i + 1) % len(x))} repeats the point before it")
    # smoothing spline through the points, parametrised by chord length
    if closed:
        px, py = np.append(x, x[0]), np.append(y, y[0])
        pl, pr = np.append(wl, wl[0]), np.append(wr, wr[0])
    else:
        px, py, pl, pr = x, y, wl, wr
    u_pts = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(px), np.diff(py)))])
    try:
        tck, _ = interpolate.splprep(
            [px, py], u=u_pts, s=len(px) * smoothing**2, per=int(closed), k=3, quiet=2
        )
    except (ValueError, TypeError) as exc:
        raise _fail(f"{name}: the centre line cannot be fitted with a spline ({exc})") from None
    # arc length along the spline, by dense sampling
    dense = np.linspace(u_pts[0], u_pts[-1], max(20 * len(px), 4000))
    dx, dy = interpolate.splev(dense, tck, der=1)
    ds = np.hypot(dx, dy)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(dense))])
    length = float(arc[-1])

    def u_of_s(s):
        return np.interp(s, arc, dense)

    n = max(int(round(length / spacing)), 8)
    s_nodes = np.linspace(0.0, length, n + 1)
    if closed:
        s_nodes = s_nodes[:-1]
    u_nodes = u_of_s(s_nodes)
    xs, ys = interpolate.splev(u_nodes, tck)
    d1x, d1y = interpolate.splev(u_nodes, tck, der=1)
    d2x, d2y = interpolate.splev(u_nodes, tck, der=2)
    curvature = (d1x * d2y - d2x * d1y) / np.power(d1x**2 + d1y**2, 1.5)
    heading = np.unwrap(np.arctan2(d1y, d1x))
    # widths: from the nearest original point's chord parameter
    w_left = np.interp(u_nodes, u_pts, pl)
    w_right = np.interp(u_nodes, u_pts, pr)
    track = Track(
        name=name,
        closed=closed,
        s=s_nodes,
        x=np.asarray(xs),
        y=np.asarray(ys),
        heading=heading,
        curvature=np.asarray(curvature),
        width_left=w_left,
        width_right=w_right,
        length=length,
        source=source,
        _spline=(tck, u_of_s),
    )
    _check_geometry(track, u_pts, where, vehicle_half_width)
    return track


def _nearest_point(u_pts, track: Track, k: int) -> int:
    tck, u_of_s = track._spline
    return int(
        np.argmin(np.abs(u_pts - u_of_s(track.s[k]))) % max(len(u_pts) - int(track.closed), 1)
    )


def _check_geometry(track: Track, u_pts, where, half_width: float) -> None:
    # Where the centre-line radius is smaller than the width on the inside, the inner edge of
    # the curvilinear frame folds (1 - n C = 0): the usable inner width is cut to 90% of the
    # radius (real data do this at tight hairpins, e.g. Norisring). Only when nothing is left
    # for the car, or the track is too tight for it on the outside too, is it an error.
    k_abs = np.abs(track.curvature)
    limit = 0.9 / np.maximum(k_abs, 1e-12)
    left_in, right_in = track.curvature > 0, track.curvature < 0
    track.width_left[left_in] = np.minimum(track.width_left[left_in], limit[left_in])
    track.width_right[right_in] = np.minimum(track.width_right[right_in], limit[right_in])
    usable = track.width_left + track.width_right - 2 * half_width
    if (usable <= 0).any():
        k = int(np.flatnonzero(usable <= 0)[0])
        raise _fail(
            f"{track.name}: near {where(_nearest_point(u_pts, track, k))} (s = {track.s[k]:.1f} m) "
            f"the centre-line radius {1 / max(k_abs[k], 1e-12):.2f} m leaves no usable width "
            f"inside the track edges"
        )
    # self-crossing of the centre line (segments that are not neighbours)
    x, y = track.x, track.y
    if track.closed:
        x, y = np.append(x, x[0]), np.append(y, y[0])
    p0 = np.stack([x[:-1], y[:-1]], axis=1)
    p1 = np.stack([x[1:], y[1:]], axis=1)
    m = len(p0)
    for i in range(m):
        j = np.arange(i + 2, m)
        if track.closed and i == 0:
            j = j[j != m - 1]
        if len(j) == 0:
            continue
        a, b = p0[i], p1[i]
        c, d = p0[j], p1[j]

        def orient(p, q, r):
            return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
                r[..., 0] - p[..., 0]
            )

        o1 = orient(a, b, c)
        o2 = orient(a, b, d)
        o3 = orient(c, d, a[None, :])
        o4 = orient(c, d, b[None, :])
        hit = (o1 * o2 < 0) & (o3 * o4 < 0)
        if hit.any():
            k2 = int(j[np.flatnonzero(hit)[0]])
            raise _fail(
                f"{track.name}: the centre line crosses itself near "
                f"{where(_nearest_point(u_pts, track, i))} "
                f"(s = {track.s[i]:.1f} m and s = {track.s[k2 % len(track.s)]:.1f} m)"
            )


# ---------------------------------------------------------------------------- files


def _read_csv(path: Path):
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise TrackError(f"{path}: track file not found") from None
    except OSError as exc:
        raise TrackError(f"{path}: cannot read track file ({exc.strerror})") from None
    rows, line_numbers = [], []
    header = ""
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            header = header or text
            continue
        parts = [p.strip() for p in text.replace(";", ",").split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            if not rows and any(c.isalpha() for c in text):  # a plain header row
                header = header or text
                continue
            raise TrackError(f"{path}:{number}: {text!r} is not a row of numbers") from None
        if len(values) not in (2, 3, 4):
            raise TrackError(
                f"{path}:{number}: {len(values)} columns; expected x,y or x,y,width or "
                "x,y,w_right,w_left"
            )
        if rows and len(values) != len(rows[0]):
            raise TrackError(
                f"{path}:{number}: {len(values)} columns where the file started with {len(rows[0])}"
            )
        rows.append(values)
        line_numbers.append(number)
    if not rows:
        raise TrackError(f"{path}: no data rows")
    return np.array(rows), line_numbers, header


def _load_csv(path: Path, *, closed: bool | None, smoothing: float, spacing: float) -> Track:
    data, line_numbers, header = _read_csv(path)
    x, y = data[:, 0], data[:, 1]
    if data.shape[1] == 4:  # TUMFTM: w_tr_right_m, w_tr_left_m
        w_right, w_left = data[:, 2], data[:, 3]
    elif data.shape[1] == 3:
        w_left = w_right = data[:, 2] / 2.0
    else:
        w_left = w_right = np.full(len(x), 5.0)  # a plain centre line: 10 m wide
    if closed is None:
        if data.shape[1] == 4 and "w_tr_right_m" in header:
            closed = True  # TUMFTM circuits are closed and do not repeat the first point
        else:
            gap = math.hypot(x[0] - x[-1], y[0] - y[-1])
            closed = gap < 3.0 * float(np.median(np.hypot(np.diff(x), np.diff(y))))
    if closed and math.hypot(x[0] - x[-1], y[0] - y[-1]) < 1e-6:
        x, y, w_left, w_right = x[:-1], y[:-1], w_left[:-1], w_right[:-1]
        line_numbers = line_numbers[:-1]
    return track_from_points(
        x,
        y,
        w_left,
        w_right,
        name=path.stem,
        closed=closed,
        smoothing=smoothing,
        spacing=spacing,
        source=str(path),
        line_of=lambda i: f"{path}:{line_numbers[i]}",
    )


# ---------------------------------------------------------------------------- built-ins


def _turtle(segments, step: float = 2.0):
    """Points of a path of straights ('S', length) and arcs ('A', radius, degrees, + = left)."""
    x, y, h = 0.0, 0.0, 0.0
    xs, ys = [x], [y]
    for seg in segments:
        if seg[0] == "S":
            n = max(int(seg[1] / step), 1)
            for _ in range(n):
                x += math.cos(h) * seg[1] / n
                y += math.sin(h) * seg[1] / n
                xs.append(x)
                ys.append(y)
        else:
            radius, angle = seg[1], math.radians(seg[2])
            n = max(int(abs(angle) * radius / step), 2)
            for _ in range(n):
                dh = angle / n
                chord = 2 * radius * math.sin(abs(dh) / 2)
                x += math.cos(h + dh / 2) * chord
                y += math.sin(h + dh / 2) * chord
                h += dh
                xs.append(x)
                ys.append(y)
    return np.array(xs), np.array(ys), h


def _closed_circuit(segments, free: tuple[int, int]):
    """Close a turtle path whose angles sum to 360 deg by choosing the lengths of two straights."""
    segs = [list(s) for s in segments]

    def end(lengths):
        for k, length in zip(free, lengths, strict=True):
            segs[k][1] = length
        xs, ys, _ = _turtle(segs, step=1000.0)  # exact end point (one chord per arc)
        return np.array([xs[-1], ys[-1]])

    base = np.array([100.0, 100.0])
    e0 = end(base)
    jac = np.column_stack([end(base + np.eye(2)[i]) - e0 for i in range(2)])
    lengths = base - np.linalg.solve(jac, e0)
    if (lengths <= 0).any():
        raise TrackError(f"built-in circuit does not close with positive straights: {lengths}")
    for k, length in zip(free, lengths, strict=True):
        segs[k][1] = float(length)
    xs, ys, _ = _turtle(segs)
    return xs[:-1], ys[:-1]


_CIRCUIT = [
    ("S", 0.0),  # main straight (free)
    ("A", 18.0, 150.0),  # T1 hairpin left
    ("S", 0.0),  # (free)
    ("A", 60.0, 70.0),  # medium left
    ("A", 80.0, -55.0),  # medium right
    ("S", 350.0),
    ("A", 220.0, 60.0),  # fast left
    ("S", 150.0),
    ("A", 35.0, 95.0),  # slow left
    ("S", 160.0),
    ("A", 45.0, -70.0),  # esses: right
    ("A", 45.0, 70.0),  # esses: left
    ("S", 180.0),
    ("A", 120.0, 40.0),  # medium-fast left onto the main straight
]
_SHORT = [
    ("S", 0.0),  # (free)
    ("A", 15.0, 90.0),
    ("S", 0.0),  # (free)
    ("A", 20.0, 90.0),
    ("S", 60.0),
    ("A", 20.0, -45.0),  # a kink right-left
    ("A", 20.0, 45.0),
    ("S", 40.0),
    ("A", 15.0, 90.0),
    ("S", 80.0),
    ("A", 18.0, 90.0),
]


def _builtin(name: str, arg: float | None, spacing: float, smoothing: float) -> Track:
    if name in CIRCUIT_FILES:
        path = Path(str(resources.files("fullmodel") / "data" / "tracks" / CIRCUIT_FILES[name]))
        track = _load_csv(path, closed=True, smoothing=smoothing, spacing=spacing)
        return replace(
            track, name=name, source=f"built-in ({path.name}, TUMFTM/racetrack-database)"
        )
    if name == "chicane-circuit":
        x, y = _closed_circuit(_CIRCUIT, free=(0, 2))
        w = np.full(len(x), 6.0)
        return track_from_points(
            x, y, w, w, name=name, closed=True, smoothing=0.5, spacing=spacing, source="built-in"
        )
    if name == "chicane-short":
        x, y = _closed_circuit(_SHORT, free=(0, 2))
        w = np.full(len(x), 5.0)
        return track_from_points(
            x, y, w, w, name=name, closed=True, smoothing=0.2, spacing=spacing, source="built-in"
        )
    if name == "skidpad":
        radius = 25.0 if arg is None else arg
        if not radius > 3.0:
            raise TrackError(f"skidpad radius = {radius!r} m: must be > 3 m")
        n = max(int(2 * math.pi * radius / 2.0), 32)
        a = np.linspace(0, 2 * math.pi, n, endpoint=False)
        x, y = radius * np.sin(a), radius * (1 - np.cos(a))
        w = np.full(n, 3.0)
        return track_from_points(
            x,
            y,
            w,
            w,
            name=f"skidpad:{radius:g}",
            closed=True,
            smoothing=0.0,
            spacing=spacing,
            source="built-in",
        )
    if name == "straight":
        length = 500.0 if arg is None else arg
        if not length > 20.0:
            raise TrackError(f"straight length = {length!r} m: must be > 20 m")
        x = np.linspace(0.0, length, max(int(length / 5.0), 8))
        w = np.full(len(x), 5.0)
        return track_from_points(
            x,
            0 * x,
            w,
            w,
            name=f"straight:{length:g}",
            closed=False,
            smoothing=0.0,
            spacing=spacing,
            source="built-in",
        )
    raise AssertionError(name)


# built-in real circuits: name -> file in fullmodel/data/tracks (TUMFTM format)
CIRCUIT_FILES = {
    "norisring": "Norisring.csv",
    "catalunya": "Catalunya.csv",
    "monza": "Monza.csv",
    "nuerburgring": "Nuerburgring.csv",
}
BUILTIN_TRACKS = (*CIRCUIT_FILES, "chicane-circuit", "chicane-short", "skidpad", "straight")


def load_track(
    name_or_path: str | Path = "nuerburgring",
    *,
    closed: bool | None = None,
    smoothing: float = 0.3,
    spacing: float = 2.0,
) -> Track:
    """A built-in track by name (``skidpad:30``, ``straight:800`` take a size), a CSV file, or
    a fastest-lap circuit XML file (:func:`fullmodel.fastest_lap.read_track`; its own points
    and curvature, so ``smoothing`` and ``spacing`` do not apply)."""
    text = str(name_or_path)
    base, _, arg = text.partition(":")
    if base in BUILTIN_TRACKS and not Path(text).exists():
        value = None
        if arg:
            try:
                value = float(arg)
            except ValueError:
                raise TrackError(f"track {text!r}: {arg!r} is not a number") from None
        return _builtin(base, value, spacing, smoothing)
    path = Path(text)
    if path.suffix.lower() == ".xml":
        from fullmodel.fastest_lap import read_track

        return read_track(path)
    if path.suffix.lower() in (".csv", ".txt") or path.exists():
        return _load_csv(path, closed=closed, smoothing=smoothing, spacing=spacing)
    raise UnknownNameError(
        f"unknown track {text!r}; {close_matches_hint(base, BUILTIN_TRACKS)} (or give a CSV path)"
    )
