"""The lap-time optimal-control problem in rooms, each with one job:

* :mod:`~fullmodel.ocp.problem`: states, controls, scales, bounds, node functions (no mesh);
* :mod:`~fullmodel.ocp.transcription`: :class:`Trapezoidal` and :class:`HermiteSimpson` on a
  mesh, returning a typed :class:`~fullmodel.ocp.layout.Layout`;
* :mod:`~fullmodel.ocp.smoothing`: the objective's smoothing terms;
* :mod:`~fullmodel.ocp.assembly`: the NLP and its derivatives (node kernels or CasADi AD);
* :mod:`~fullmodel.ocp.solver`: :class:`SolverOptions` and the IPOPT solvers;
* :mod:`~fullmodel.ocp.guess`, :mod:`~fullmodel.ocp.ladder`: starts and the start ladder;
* :mod:`~fullmodel.ocp.sensitivity`, :mod:`~fullmodel.ocp.result`: gradients and results.

:class:`fullmodel.laptime.LapTimeProblem` is their public face.
"""

from fullmodel.ocp.layout import Layout, NlpFunctions
from fullmodel.ocp.problem import LapOcp, ProblemError
from fullmodel.ocp.solver import SolverOptions
from fullmodel.ocp.transcription import HermiteSimpson, Trapezoidal

__all__ = ["HermiteSimpson", "LapOcp", "Layout", "NlpFunctions", "ProblemError",
           "SolverOptions", "Trapezoidal"]
