"""Where everything sits in the NLP's decision vector, and the functions built for one NLP.

Owns: :class:`Layout` (the sizes of a transcription's blocks and the slicing of a decision
vector into them) and :class:`NlpFunctions` (constraint bounds and the CasADi functions of one
built NLP: lap time, derivatives for IPOPT, the design sensitivities). Touches nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Layout:
    """Block sizes of a decision vector w = (X, U, A[, XM, UM, AM][, E], P_free): ``nx``
    states, ``nu`` controls and ``na`` generalised accelerations at each of ``n_nodes`` nodes
    (``N`` intervals; a closed lap's node N is node 0) and, with ``midpoints``, at the ``N``
    interval midpoints; the energy state at ``N + 1`` nodes when ``energy``; ``n_free`` freed
    design variables last."""

    nx: int
    nu: int
    na: int
    N: int
    n_nodes: int
    midpoints: bool
    energy: bool
    n_free: int

    @property
    def n_points(self) -> int:
        """Points where the node function is evaluated: the nodes, then the midpoints."""
        return self.n_nodes + (self.N if self.midpoints else 0)

    def blocks(self) -> tuple[tuple[str, int, int], ...]:
        """(name, rows, columns) of each block of w in order, the freed variables excluded."""
        out = [("X", self.nx, self.n_nodes), ("U", self.nu, self.n_nodes),
               ("A", self.na, self.n_nodes)]
        if self.midpoints:
            out += [("XM", self.nx, self.N), ("UM", self.nu, self.N), ("AM", self.na, self.N)]
        if self.energy:
            out.append(("E", 1, self.N + 1))
        return tuple(out)

    def offset(self, name: str) -> int:
        """Index in w of the first entry of block ``name``."""
        o = 0
        for block, rows, cols in self.blocks():
            if block == name:
                return o
            o += rows * cols
        raise KeyError(name)

    def block(self, w: np.ndarray, name: str) -> np.ndarray:
        """Block ``name`` of the decision vector ``w`` as a (rows x columns) array."""
        for block, rows, cols in self.blocks():
            if block == name:
                o = self.offset(name)
                return w[o : o + rows * cols].reshape(rows, cols, order="F")
        raise KeyError(name)

    @property
    def energy_end(self) -> int:
        """Index in w of the energy state at the end of the lap (energy-limited laps)."""
        return self.offset("E") + self.N


@dataclass
class NlpFunctions:
    """One built NLP: ``lbg``/``ubg``, ``lap_of(w, p)`` -> (lap time, smoothing); with the
    structured derivatives (:mod:`fullmodel.ocp.assembly`) IPOPT's ``grad_f``, ``jac_g``,
    ``hess_lag``, and at a solution ``objective_p(w, p, lam_g)`` (d objective / dp) and
    ``sensitivity(w, p, lam_g)`` (the blocks of :func:`fullmodel.ocp.sensitivity
    .lap_gradient`); with CasADi's own derivatives instead ``symbols`` (w, p, f, g, lap)
    from which the sensitivity is built when first needed."""

    layout: Layout
    lbg: np.ndarray
    ubg: np.ndarray
    lap_of: ca.Function
    grad_f: ca.Function | None = None
    jac_g: ca.Function | None = None
    hess_lag: ca.Function | None = None
    objective_p: ca.Function | None = None
    sensitivity: ca.Function | None = None
    symbols: dict | None = None

    @property
    def structured(self) -> bool:
        return self.symbols is None
