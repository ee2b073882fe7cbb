"""IPOPT for the lap-time NLP: its options, and one solver per (freed variables, start kind).

Owns: :class:`SolverOptions` (every option of the solve, checked, with errors that list the
allowed values), the IPOPT option dict of a cold or warm start, and :class:`Solvers` (the
cache of built NLPs and IPOPT instances, each with its :class:`~fullmodel.watch.AttemptWatch`).
Touches the assembly (:mod:`fullmodel.ocp.assembly`) to build NLPs; knows nothing of guesses
or results.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from fullmodel.ocp import assembly
from fullmodel.ocp.problem import ProblemError
from fullmodel.watch import AttemptWatch

LINEAR_SOLVERS = ("mumps", "spral")

_CHOICES = dict(
    hessian=("exact", "limited-memory"),
    jacobian=("exact", "finite-difference"),
    mu_strategy=("monotone", "adaptive"),
    derivatives=("kernels", "casadi"),
    compile=(None, "auto", "on", "off"),
    linear_solver=LINEAR_SOLVERS,
)


@dataclass(frozen=True)
class SolverOptions:
    """How the NLP is solved (the arguments of :class:`~fullmodel.laptime.LapTimeProblem`
    with the same names). ``linear_solver``: IPOPT's sparse symmetric solver, "mumps" (the
    default) or "spral" (in the CasADi wheel; it needs ``OMP_CANCELLATION=TRUE`` and
    ``OMP_PROC_BIND=TRUE`` in the environment before the process starts)."""

    hessian: str = "exact"
    jacobian: str = "exact"
    tol: float = 1e-6
    max_iter: int = 1500
    max_wall_time: float = 600.0
    print_level: int = 0
    mu_strategy: str = "monotone"
    mu_init: float = 1e-2
    ipopt_options: dict = field(default_factory=dict)
    derivatives: str = "kernels"
    compile: str | None = None
    threads: int = 1
    warm_mu_init: float = 1e-8
    warm_max_iter: int = 40
    linear_solver: str = "mumps"

    def __post_init__(self):
        for name, allowed in _CHOICES.items():
            value = getattr(self, name)
            if value not in allowed:
                shown = ", ".join(repr(a) for a in allowed)
                raise ProblemError(f"{name} = {value!r}; expected one of {shown}")
        if not int(self.threads) >= 1:
            raise ProblemError(f"threads = {self.threads!r}; expected an integer >= 1")
        object.__setattr__(self, "threads", int(self.threads))
        object.__setattr__(self, "ipopt_options", dict(self.ipopt_options or {}))
        for name in ("mu_init", "warm_mu_init"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "warm_max_iter", int(self.warm_max_iter))

    @property
    def structured(self) -> bool:
        """Whether the NLP's derivatives come from the node kernels (else CasADi's AD)."""
        return self.derivatives == "kernels" and self.hessian == "exact" and (
            self.jacobian == "exact"
        )

    def ipopt(self, mu_strategy: str, warm: float | bool, cap: int | None) -> dict:
        """IPOPT's options for a cold start (``warm`` False) or a primal-dual warm start with
        the barrier restarted at ``warm`` and at most ``cap`` iterations."""
        opts = {
            "ipopt.print_level": self.print_level,
            "print_time": False,
            "ipopt.tol": self.tol,
            "ipopt.max_iter": self.max_iter,
            "ipopt.max_wall_time": self.max_wall_time,
            "ipopt.linear_solver": self.linear_solver,
            "ipopt.mu_strategy": mu_strategy,
            "ipopt.mu_init": self.mu_init,
            "ipopt.sb": "yes",
            # cold start: equality multipliers at 0 instead of IPOPT's least-squares estimate,
            # bound multipliers mu/slack (LapTimeProblem's docstring: a third fewer iterations)
            "ipopt.constr_mult_init_max": 0.0,
            "ipopt.bound_mult_init_method": "mu-based",
        }
        opts.update({f"ipopt.{k}": v for k, v in self.ipopt_options.items()})
        if warm:
            # primal-dual warm start from a solution on the same mesh: start IPOPT near the
            # solution (small barrier, multipliers kept, bounds pushed only slightly)
            opts.update(
                {
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.warm_start_bound_push": 1e-6,
                    "ipopt.warm_start_slack_bound_push": 1e-6,
                    "ipopt.warm_start_mult_bound_push": 1e-6,
                    "ipopt.mu_init": float(warm),
                    "ipopt.max_iter": min(cap, self.max_iter),
                }
            )
        if self.hessian == "limited-memory":
            opts["ipopt.hessian_approximation"] = "limited-memory"
        if self.jacobian == "finite-difference":
            # the paper's method: IPOPT's finite-difference constraint Jacobian (on CasADi's
            # sparsity pattern); combine with hessian="limited-memory" as in section IV-C
            opts["ipopt.jacobian_approximation"] = "finite-difference-values"
        return opts


class Solvers:
    """The NLPs of a transcription (one per set of freed variables) and their IPOPT solvers
    (one per start kind), built on first use and kept."""

    def __init__(self, tr, options: SolverOptions):
        self.tr, self.options = tr, options
        self._solvers: dict[tuple, tuple] = {}
        self._nlps: dict[tuple, tuple] = {}

    def nlp(self, free: tuple):
        """The NLP dict and its :class:`~fullmodel.ocp.layout.NlpFunctions` for ``free``."""
        if free not in self._nlps:
            if self.options.structured:
                kernels = self.tr.ocp.node_kernels(self.options.compile)
                self._nlps[free] = assembly.structured_nlp(
                    self.tr, free, kernels, self.options.threads
                )
            else:
                self._nlps[free] = assembly.casadi_ad_nlp(self.tr, free)
        return self._nlps[free]

    def get(self, free: tuple, warm: bool | float = False, mu_strategy: str | None = None,
            cap: int | None = None):
        """``(solver, functions)`` for ``free``; ``warm`` is False for a cold start, else True
        (barrier restarted at ``warm_mu_init``) or the barrier to restart at; ``cap`` the
        iteration limit of a warm start (default ``warm_max_iter``)."""
        o = self.options
        mu_strategy = mu_strategy or o.mu_strategy
        if warm is True:
            warm = o.warm_mu_init
        cap = int(cap or o.warm_max_iter) if warm else None
        key = (free, warm, mu_strategy, cap)  # (the options are the instance's)
        if key not in self._solvers:
            nlp, functions = self.nlp(free)
            opts = o.ipopt(mu_strategy, warm, cap)
            if functions.structured:
                opts.update(
                    grad_f=functions.grad_f,
                    jac_g=functions.jac_g,
                    hess_lag=functions.hess_lag,
                    calc_lam_p=False,  # the design gradient comes from the kernels
                    calc_lam_x=False,  # IPOPT's own bound multipliers
                    calc_multipliers=False,
                )
            # the watch (fullmodel.watch) stops a run past the call's deadline, past the cold
            # cap or with a stalled objective; the solver keeps it alive
            watch = AttemptWatch(nlp["x"].numel(), nlp["g"].numel(), nlp["p"].numel())
            opts["iteration_callback"] = watch
            solver = ca.nlpsol("laptime", "ipopt", nlp, opts)
            solver.watch = watch
            self._solvers[key] = (solver, functions)
        return self._solvers[key]
