"""The Magic Formula tire as a traced CasADi Function with a numpy front end."""

from __future__ import annotations

import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from fullmodel.errors import TireInputError
from fullmodel.tire.equations import (
    DEFAULT_REGULARISATION,
    OUTPUT_NAMES,
    Regularisation,
    magic_formula_expressions,
)
from fullmodel.tire.parameters import TireParameters, parameters_from_tir
from fullmodel.tire.tirfile import read_tir

__all__ = ["TireModel", "MagicFormula", "INPUT_NAMES", "FORCE_NAMES"]

_CHUNK = 1024  # points per call of the compiled map (jit=True)

INPUT_NAMES = ("fz", "slip_ratio", "slip_angle", "camber", "vx")
FORCE_NAMES = ("Fx", "Fy", "Mx", "My", "Mz")


class TireModel:
    """What every tire model of chicane offers the vehicle model, the QSS lap and the tools.

    A subclass sets :attr:`function` (a ``casadi.Function`` of the scalar inputs
    :data:`INPUT_NAMES` with the outputs of :data:`~fullmodel.tire.equations.OUTPUT_NAMES`,
    forces and moments in ISO-W axes: positive slip angle gives negative Fy),
    :attr:`jacobian_function` (the five forces and moments and their 5 x 5 Jacobian) and the
    properties below; this class evaluates both on numpy batches through CasADi's zero-copy
    buffers.
    """

    function: ca.Function
    jacobian_function: ca.Function

    @property
    def fnomin(self) -> float:  # pragma: no cover - abstract
        """A nominal load [N] that sets the scale of load grids."""
        raise NotImplementedError

    @property
    def unloaded_radius(self) -> float:  # pragma: no cover - abstract
        """Free radius R0 [m]."""
        raise NotImplementedError

    def vertical_properties(self) -> dict:  # pragma: no cover - abstract
        """``stiffness`` [N/m] (None when the source gives none), ``damping`` [N s/m],
        ``unloaded_radius`` [m], ``nominal_load`` [N] and the effective rolling radius
        coefficients ``breff, dreff, freff`` (None: the loaded radius rolls), as the 14-DOF
        model reads them."""
        raise NotImplementedError


    def _build_functions(self, name: str, syms, out: dict) -> None:
        """``function`` (every output of :data:`OUTPUT_NAMES`) and ``jacobian_function`` (the
        five forces and their 5x5 Jacobian) from the output expressions ``out`` of ``syms``."""
        options = {"cse": True}
        self.function = ca.Function(
            name,
            syms,
            # densify: a structurally zero output (Mx of a file without QSX) would otherwise
            # have no nonzero and the zero-copy buffer would leave its memory unwritten.
            [ca.densify(out[n]) for n in OUTPUT_NAMES],
            list(INPUT_NAMES),
            list(OUTPUT_NAMES),
            options,
        )
        forces = ca.vertcat(*[out[n] for n in FORCE_NAMES])
        jac = ca.jacobian(forces, ca.vertcat(*syms))
        self.jacobian_function = ca.Function(
            f"{name}_jacobian",
            syms,
            [ca.densify(forces), ca.densify(ca.reshape(jac, 25, 1))],
            list(INPUT_NAMES),
            ["forces", "jac"],
            options,
        )
    def _map(self, which: str, n: int) -> ca.Function:
        mapped = self.__dict__.setdefault("_mapped", {})
        key = (which, n)
        if key not in mapped:
            base = self.function if which == "f" else self.jacobian_function
            if len(mapped) > 16:  # a few batch sizes are reused; keep memory bounded
                mapped.clear()
            mapped[key] = base.map(n)
        return mapped[key]

    @staticmethod
    def _inputs(fz, slip_ratio, slip_angle, camber, vx) -> tuple[np.ndarray, ...]:
        try:
            arrays = np.broadcast_arrays(
                *[np.asarray(a, dtype=float) for a in (fz, slip_ratio, slip_angle, camber, vx)]
            )
        except ValueError as exc:
            shapes = [np.shape(a) for a in (fz, slip_ratio, slip_angle, camber, vx)]
            raise TireInputError(
                f"tire inputs {', '.join(INPUT_NAMES)} must be numbers of shapes that "
                f"broadcast together, got shapes {shapes} ({exc})"
            ) from None
        for name, a in zip(INPUT_NAMES, arrays, strict=True):
            bad = ~np.isfinite(a)
            if bad.any():
                i = int(np.flatnonzero(bad.ravel())[0])
                raise TireInputError(
                    f"tire input {name}[{i}] = {float(a.ravel()[i])} is not a finite number"
                )
        fz_arr = arrays[0]
        if (fz_arr <= 0).any():
            i = int(np.flatnonzero((fz_arr <= 0).ravel())[0])
            raise TireInputError(
                f"tire input fz[{i}] = {fz_arr.ravel()[i]:g} N: the normal load must be > 0 "
                "(the tire model describes a tyre in contact)"
            )
        return arrays

    def evaluate(
        self,
        *,
        fz,
        slip_ratio=0.0,
        slip_angle=0.0,
        camber=0.0,
        vx=20.0,
        outputs: tuple[str, ...] | None = None,
    ) -> dict[str, np.ndarray]:
        """Evaluate at numpy inputs (broadcast together); returns a dict of arrays of that shape.

        Raises :class:`TireInputError` for NaN/inf inputs or fz <= 0.
        """
        arrays = self._inputs(fz, slip_ratio, slip_angle, camber, vx)
        shape = arrays[0].shape
        res = self._call("f", arrays, [1] * len(OUTPUT_NAMES))
        names = OUTPUT_NAMES if outputs is None else outputs
        idx = {name: i for i, name in enumerate(OUTPUT_NAMES)}
        return {k: res[idx[k]].reshape(shape) for k in names}

    def evaluate_with_jacobian(
        self, *, fz, slip_ratio=0.0, slip_angle=0.0, camber=0.0, vx=20.0
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Forces and moments plus their Jacobian, shape ``(n, 5, 5)``: d(Fx..Mz)/d(inputs)."""
        arrays = self._inputs(fz, slip_ratio, slip_angle, camber, vx)
        shape = arrays[0].shape
        forces, jac = self._call("j", arrays, [5, 25])
        forces = forces.reshape(-1, 5)
        # CasADi stores the 5x5 Jacobian column-major: jac[k, i, j] = d out_i / d in_j.
        jac = jac.reshape(-1, 5, 5).transpose(0, 2, 1)
        return {k: forces[:, i].reshape(shape) for i, k in enumerate(FORCE_NAMES)}, jac

    def _call(self, which: str, arrays, out_rows: list[int]) -> list[np.ndarray]:
        """Evaluate the mapped Function through CasADi's zero-copy buffer interface.

        Converting numpy arrays to ``DM`` and back costs more than the tire itself; the buffer
        reads the inputs and writes the outputs in place.
        """
        n = max(int(arrays[0].size), 1)
        inputs = [np.ascontiguousarray(a, dtype=float).reshape(n) for a in arrays]
        results = [np.empty((n, rows)) for rows in out_rows]  # row-major: point by point
        done = 0
        compiled = self.__dict__.get("_compiled", {}).get(which)
        if compiled is not None and n >= _CHUNK:
            full = n - n % _CHUNK
            self._run(compiled, [a[:full] for a in inputs], [r[:full] for r in results], _CHUNK)
            done = full
        if done < n:
            self._run(
                self._map(which, n - done),
                [a[done:] for a in inputs],
                [r[done:] for r in results],
                n - done,
            )
        return [r.reshape(-1) for r in results]

    @staticmethod
    def _run(function: ca.Function, inputs, results, chunk: int) -> None:
        """Call ``function`` (mapped over ``chunk`` points) on consecutive chunks, in place."""
        buffer, trigger = function.buffer()  # keep ``buffer`` alive while ``trigger`` runs
        for start in range(0, len(inputs[0]), chunk):
            stop = start + chunk
            for i, a in enumerate(inputs):
                buffer.set_arg(i, memoryview(a[start:stop].reshape(-1)))
            for i, r in enumerate(results):
                buffer.set_res(i, memoryview(r[start:stop].reshape(-1)))
            trigger()



class MagicFormula(TireModel):
    """Steady-state Magic Formula tire (MF 5.2 / PAC2002 or MF 6.1) from a ``.tir`` file.

    The equations (:mod:`fullmodel.tire.equations`) are traced once into :attr:`function`, a
    ``casadi.Function`` named ``magic_formula`` with scalar inputs ``fz`` [N], ``slip_ratio``
    [-], ``slip_angle`` [rad], ``camber`` [rad], ``vx`` [m/s] and outputs ``Fx, Fy`` [N],
    ``Mx, My, Mz`` [N m], the pure-slip forces ``Fx0, Fy0`` [N], the slip stiffness ``Kxk``
    [N] and cornering stiffness ``Kya`` [N/rad] at the operating point, and the friction
    coefficients ``mux, muy`` [-]. Forces and moments are in the ISO-W axes of the file.

    Parameters
    ----------
    parameters: the coefficient set (see :meth:`from_tir`).
    limit_checks: saturate inputs to the file's ranges and reduce forces below VXLOW (TNO
        "limit checks"); off by default so that the NLP sees one smooth model.
    pressure: inflation pressure [Pa] for MF 6.1 (default INFLPRES of the file).
    regularisation: the small guards of the equations.
    jit: compile the batch evaluation to machine code with the system C compiler (CasADi's
        JIT, under a second once); numbers are identical, batches are about 3x faster.
        :attr:`function`, the symbolic path used by the vehicle model and the NLP, is the
        same either way.
    """

    def __init__(
        self,
        parameters: TireParameters,
        *,
        limit_checks: bool = False,
        pressure: float | None = None,
        regularisation: Regularisation = DEFAULT_REGULARISATION,
        jit: bool = False,
    ):
        self.parameters = parameters
        self.jit = jit
        self.limit_checks = limit_checks
        self.regularisation = regularisation
        syms = [ca.SX.sym(n) for n in INPUT_NAMES]
        out = magic_formula_expressions(
            parameters,
            *syms,
            pressure=pressure,
            limit_checks=limit_checks,
            reg=regularisation,
        )
        self._build_functions("magic_formula", syms, out)
        # With jit, a map over a fixed chunk of points is compiled as one C function (the loop
        # inside C is 1.7x faster than CasADi mapping a compiled scalar Function); batches are
        # cut into chunks and the remainder goes through the virtual machine.
        self._compiled: dict[str, ca.Function] = {}
        if jit:
            for which, base in (("f", self.function), ("j", self.jacobian_function)):
                args = [ca.MX.sym(name, 1, _CHUNK) for name in INPUT_NAMES]
                self._compiled[which] = ca.Function(
                    f"{base.name()}_chunk",
                    args,
                    base.map(_CHUNK)(*args),
                    {
                        "jit": True,
                        "compiler": "shell",
                        "jit_cleanup": True,
                        "jit_temp_suffix": True,
                        "jit_options": {"flags": ["-O2", "-fno-math-errno"], "verbose": False},
                    },
                )

    @classmethod
    def from_tir(cls, path: str | Path, **options) -> MagicFormula:
        """Read a ``.tir`` file and build the model (options as for the constructor); a file
        that looks cut (:meth:`TireParameters.cut_note`) gives a :class:`UserWarning` naming
        the section, which ``chicane tire show`` prints too."""
        params = parameters_from_tir(read_tir(path))
        if params.cut_note():
            warnings.warn(params.cut_note(), UserWarning, stacklevel=2)
        return cls(params, **options)

    @property
    def version(self) -> str:
        return self.parameters.version

    @property
    def fnomin(self) -> float:
        return self.parameters.fnomin

    @property
    def unloaded_radius(self) -> float:
        return self.parameters.unloaded_radius

    def vertical_properties(self) -> dict:
        vert = self.parameters.vertical
        return dict(
            stiffness=vert.get("VERTICAL_STIFFNESS"),
            damping=vert.get("VERTICAL_DAMPING", 0.0),
            unloaded_radius=self.parameters.unloaded_radius,
            nominal_load=self.parameters.fnomin,
            breff=vert.get("BREFF"),
            dreff=vert.get("DREFF"),
            freff=vert.get("FREFF"),
            source=self.parameters.source,
        )

    def summary(self) -> str:
        """A few lines describing the tire: version, size, friction and stiffness at FNOMIN."""
        p = self.parameters
        r = self.evaluate(fz=p.fnomin, vx=p.values["LONGVL"])
        lines = [
            f"tire file      {p.source}",
            f"MF version     {p.version}",
            f"FNOMIN         {p.fnomin:.1f} N",
            f"R0             {p.unloaded_radius:.4f} m",
            f"LONGVL         {p.values['LONGVL']:.2f} m/s",
            f"mu_x, mu_y     {float(r['mux']):.3f}, {float(r['muy']):.3f} at FNOMIN",
            f"K_x / Fz       {float(r['Kxk']) / p.fnomin:.2f} per unit slip ratio",
            f"K_y / Fz       {float(r['Kya']) / p.fnomin:.2f} per rad",
            f"defaulted keys {len(p.defaulted)}",
        ]
        if p.cut_note():
            lines.append(f"warning        {p.cut_note()}")
        return "\n".join(lines)
