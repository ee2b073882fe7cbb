"""Node kernels of the lap-time NLP and their compiled-code cache.

The transcription evaluates one SX function, the node function (dynamics, dt/ds and path
constraints of one mesh point), at every node and midpoint. IPOPT needs its value, Jacobian and
the Hessian of a weighted sum of its outputs at every iteration; the rest of the NLP (defects,
lap-time quadrature, smoothing) is linear or a few vector operations. So the node function is
differentiated once, per point, into three kernels of the local variables z = (x, u, a, p):

* ``value``: y = node(z, kappa);
* ``jac``: y and the nonzeros of dy/dz (fixed pattern);
* ``hess``: the nonzeros of d2(mu . y)/dz2 for output weights mu (fixed symmetric pattern);

and :class:`~fullmodel.laptime.LapTimeProblem` assembles the NLP's derivatives from them with
constant sparse matrices. Measured on Catalunya (HS 20 m, 464 points, one core): CasADi's
automatic Hessian of the ``map``-ped graph took about 1 s per IPOPT iteration; the Hessian kernel
takes 210 ms in CasADi's virtual machine and 49 ms compiled with gcc -O1 (Jacobian kernel: 74 ms
and 13 ms), so a whole cold solve went from 105 s to 44 s (virtual machine) and 25 s (compiled),
most of the rest being IPOPT's own linear algebra (``bench/bench_laptime.py speed``).

Compiled code is kept on disk (:func:`cache_dir`: ``$CHICANE_CACHE_DIR``, else
``$XDG_CACHE_HOME/chicane``, else ``~/.cache/chicane``), one folder per entry named by the
SHA-256 of everything that defines the shared library: the generated C source (which carries
the model structure, vehicle constants, scaling and design-variable set), the compiler and its
version, the flags and CasADi's version. The mesh and the track are not in the kernels, so one
entry serves every circuit and every design of a campaign. An entry is built in a private
temporary folder and moved into place with one atomic rename while holding a file lock, so
concurrent workers building the same entry wait for one build and end with one entry. On load
the library's SHA-256 is checked against the entry's manifest and the kernels are evaluated at
a fixed point against the virtual-machine kernels (relative 1e-9); a corrupt or stale entry is
logged, removed and rebuilt, never used.

Compiler flags: ``-O1`` by measurement (``bench/bench_laptime.py flags``): ``-O0`` builds
faster but runs the Hessian kernel about 3x slower; ``-O2`` builds slower for no run-time gain
on these straight-line kernels.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from fullmodel.errors import ChicaneError

log = logging.getLogger("chicane.kernels")

FLAGS = ("-O1",)
KERNELS = ("value", "jac", "hess")
MANIFEST = "manifest.json"
LIBRARY = "kernels.so"


class KernelCacheError(ChicaneError, RuntimeError):
    """The compiled-kernel cache cannot be used (no compiler, unwritable folder)."""


def cache_dir() -> Path:
    """The folder of compiled kernels: ``$CHICANE_CACHE_DIR``, else ``$XDG_CACHE_HOME/chicane``
    else ``~/.cache/chicane`` (with a ``kernels`` subfolder)."""
    root = os.environ.get("CHICANE_CACHE_DIR")
    if root:
        return Path(root).expanduser() / "kernels"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "chicane" / "kernels"


def compile_mode() -> str:
    """``CHICANE_COMPILE``: "auto" (compile when a C compiler is found; the default), "off"
    (virtual-machine kernels), "on" (compile or fail)."""
    mode = os.environ.get("CHICANE_COMPILE", "auto").strip().lower() or "auto"
    if mode not in ("auto", "on", "off"):
        raise KernelCacheError(f"CHICANE_COMPILE = {mode!r}; expected 'auto', 'on' or 'off'")
    return mode


class NodeKernels:
    """The three kernels of a node function with inputs (xi, ui, ai, p, kappa).

    ``z`` stacks (xi, ui, ai, p); ``jac_sparsity`` (ny x nz) and ``hess_sparsity`` (nz x nz,
    symmetric, both triangles) give the order of the kernels' nonzero outputs.
    """

    def __init__(self, node: ca.Function, point=None):
        sizes = [node.nnz_in(i) for i in range(node.n_in())]
        self.nx, self.nu, self.na, self.np = sizes[:4]
        self.nz = self.nx + self.nu + self.na + self.np
        z = ca.SX.sym("z", self.nz)
        kappa = ca.SX.sym("kappa")
        cuts = np.cumsum([0, self.nx, self.nu, self.na, self.np])
        parts = [z[int(a) : int(b)] for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
        y = ca.vertcat(*node(*parts, kappa))
        self.ny = int(y.numel())
        mu = ca.SX.sym("mu", self.ny)
        jac = ca.jacobian(y, z)
        hess = ca.hessian(ca.dot(mu, y), z)[0]
        self.jac_sparsity = jac.sparsity()
        self.hess_sparsity = hess.sparsity()
        opts = {"cse": True}
        self.vm = {
            "value": ca.Function("chicane_value", [z, kappa], [y], opts),
            "jac": ca.Function("chicane_jac", [z, kappa], [y, jac.nz[:]], opts),
            "hess": ca.Function("chicane_hess", [z, kappa, mu], [hess.nz[:]], opts),
        }
        self.functions = dict(self.vm)
        self.compiled: Path | None = None
        self._point = point

    def source(self) -> str:
        """The C source of the three kernels (deterministic for a given model)."""
        cg = ca.CodeGenerator("chicane_kernels.c", {"with_header": False})
        for name in KERNELS:
            cg.add(self.vm[name])
        # CasADi's naming convention for an external's Jacobian: nlpsol builds (but IPOPT never
        # calls) a gradient graph of the NLP, which needs the value kernel to be differentiable
        cg.add(self.vm["value"].jacobian())
        return cg.dump()

    def test_point(self):
        """A fixed point to compare compiled and virtual-machine kernels: the physical point
        given at construction (a rolling car, the vehicle's design) with a fixed small
        perturbation, else a random one near zero; random output weights."""
        rng = np.random.default_rng(12345)
        if self._point is not None:
            z0, kappa = self._point
            z = np.asarray(z0, dtype=float) * (1 + 1e-3 * rng.standard_normal(self.nz))
        else:
            z, kappa = 0.1 * rng.standard_normal(self.nz), 1e-3
        mu = rng.standard_normal(self.ny)
        return z, kappa, mu

    def agree(self, functions: dict, rtol: float = 1e-9) -> str | None:
        """None when ``functions`` reproduce the VM kernels at the test point, else why not."""
        z, kappa, mu = self.test_point()
        for name in KERNELS:
            args = (z, kappa, mu) if name == "hess" else (z, kappa)
            try:
                ref = self.vm[name](*args)
                got = functions[name](*args)
            except Exception as exc:  # a library that loads but cannot run
                return f"kernel {name!r} failed to evaluate: {exc}"
            ref = ref if isinstance(ref, tuple | list) else [ref]
            got = got if isinstance(got, tuple | list) else [got]
            for r, g in zip(ref, got, strict=True):
                r, g = np.asarray(r).ravel(), np.asarray(g).ravel()
                if r.shape != g.shape:
                    return f"kernel {name!r} has {g.size} outputs, expected {r.size}"
                if not np.array_equal(np.isfinite(r), np.isfinite(g)):
                    return f"kernel {name!r} is finite where the model is not, or not where it is"
                r, g = r[np.isfinite(r)], g[np.isfinite(g)]
                scale = max(1.0, float(np.max(np.abs(r))) if r.size else 1.0)
                err = float(np.max(np.abs(r - g))) / scale if r.size else 0.0
                if err > rtol:
                    return f"kernel {name!r} differs from the model by {err:.3g} (relative)"
        return None

    def use_compiled(self, mode: str | None = None) -> bool:
        """Replace the VM kernels by compiled ones from the cache (building the entry when
        missing); False (VM kernels kept) when ``mode`` is "off" or no compiler is found
        in "auto" mode."""
        mode = mode or compile_mode()
        if mode == "off":
            return False
        try:
            self.functions, self.compiled = load_or_build(self)
            return True
        except KernelCacheError as exc:
            if mode == "on":
                raise
            log.warning("compiled kernels unavailable (%s); using CasADi's virtual machine", exc)
            return False


def _compiler() -> tuple[str, str]:
    cc = os.environ.get("CC", "gcc")
    path = shutil.which(cc)
    if path is None:
        raise KernelCacheError(
            f"C compiler {cc!r} not found on PATH (set CC or CHICANE_COMPILE=off)"
        )
    try:
        version = subprocess.run(
            [path, "--version"], capture_output=True, text=True, timeout=30
        ).stdout.splitlines()[0]
    except (OSError, subprocess.SubprocessError, IndexError) as exc:
        raise KernelCacheError(f"C compiler {path!r} does not run: {exc}") from exc
    return path, version


def entry_key(source: str, compiler_version: str, flags=FLAGS) -> str:
    h = hashlib.sha256()
    for part in (source, compiler_version, " ".join(flags), ca.__version__, "chicane-kernels/1"):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _load(entry: Path, kernels: NodeKernels) -> dict:
    """The kernels of ``entry``; raises ValueError with the reason when it must not be used."""
    try:
        manifest = json.loads((entry / MANIFEST).read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"manifest unreadable: {exc}") from exc
    lib = entry / LIBRARY
    if not lib.is_file():
        raise ValueError("library missing")
    digest = _sha256(lib)
    if digest != manifest.get("sha256"):
        raise ValueError(
            f"library checksum {digest[:12]} != manifest {str(manifest.get('sha256'))[:12]}"
        )
    try:
        functions = {n: ca.external(kernels.vm[n].name(), str(lib)) for n in KERNELS}
    except RuntimeError as exc:
        raise ValueError(f"library does not load: {str(exc).splitlines()[-1]}") from exc
    why = kernels.agree(functions)
    if why:
        raise ValueError(why)
    return functions


def _build(entry: Path, source: str, compiler: str, version: str, flags) -> None:
    root = entry.parent
    tmp = Path(tempfile.mkdtemp(prefix=f".build-{entry.name}-", dir=root))
    try:
        (tmp / "chicane_kernels.c").write_text(source)
        t0 = time.perf_counter()
        proc = subprocess.run(
            [compiler, *flags, "-shared", "-fPIC", "chicane_kernels.c", "-o", LIBRARY, "-lm"],
            cwd=tmp,
            capture_output=True,
            text=True,
        )
        seconds = time.perf_counter() - t0
        if proc.returncode != 0:
            raise KernelCacheError(
                f"{compiler} failed on the kernels (exit {proc.returncode}): "
                f"{proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else 'no output'}"
            )
        (tmp / "chicane_kernels.c").unlink()  # 3-6 MB; the key already fixes it
        manifest = dict(
            sha256=_sha256(tmp / LIBRARY),
            compiler=version,
            flags=list(flags),
            casadi=ca.__version__,
            build_seconds=round(seconds, 2),
            built=time.strftime("%Y-%m-%dT%H:%M:%S"),
        )
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1))
        os.rename(tmp, entry)  # atomic: readers see no entry or a complete one
        log.info("compiled kernels in %.1f s into %s", seconds, entry)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def load_or_build(kernels: NodeKernels, flags=FLAGS, root: Path | None = None):
    """(compiled kernels, entry folder): from the cache, built there first when missing,
    rebuilt when corrupt or stale."""
    compiler, version = _compiler()
    source = kernels.source()
    root = Path(root) if root is not None else cache_dir()
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KernelCacheError(
            f"kernel cache folder {str(root)!r} cannot be created: {exc}"
        ) from exc
    entry = root / entry_key(source, version, flags)
    lock_path = root / f"{entry.name}.lock"
    try:
        lock = open(lock_path, "a")
    except OSError as exc:
        raise KernelCacheError(f"kernel cache folder {str(root)!r} is not writable: {exc}") from exc
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one build per entry; others wait and load it
        if entry.exists():
            try:
                return _load(entry, kernels), entry
            except ValueError as why:
                log.warning(
                    "kernel cache entry %s is corrupt or stale (%s); rebuilding", entry, why
                )
                dead = entry.with_name(f".dead-{entry.name}-{os.getpid()}")
                os.rename(entry, dead)
                shutil.rmtree(dead, ignore_errors=True)
        log.info("compiling the lap-time kernels (once per model structure) into %s", entry)
        _build(entry, source, compiler, version, flags)
        try:
            return _load(entry, kernels), entry
        except ValueError as why:
            shutil.rmtree(entry, ignore_errors=True)  # never left for a later load
            raise KernelCacheError(f"freshly built kernels in {entry} are unusable: {why}") from why
