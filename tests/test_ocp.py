"""The rooms of the lap-time problem (fullmodel/ocp): the transcriptions' quadrature against
analytic integrals, the typed layout against the NLP it describes, the solver options' checks."""

from __future__ import annotations

import numpy as np
import pytest

import fullmodel as fm
from fullmodel.ocp import HermiteSimpson, ProblemError, SolverOptions, Trapezoidal
from fullmodel.track import track_from_points


@pytest.fixture(scope="module")
def oval():
    a = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    w = np.full(len(a), 4.0)
    return track_from_points(60 * np.sin(a), 40 * (1 - np.cos(a)), w, w, name="oval",
                             closed=True, smoothing=0.0)


@pytest.fixture(scope="module")
def problems(oval):
    car = fm.load_vehicle()
    return {
        scheme: fm.LapTimeProblem(car, oval, spacing=15.0, scheme=scheme,
                                  design_variables=["gear_ratio"], compile="off")
        for scheme in ("hermite-simpson", "trapezoidal")
    }


def test_quadrature_is_exact_to_its_order(problems):
    """Simpson's rule integrates a cubic exactly, the trapezoidal rule a straight line (and not
    a parabola): the rules the lap time, the energy state and the defects use. 1e-9 relative:
    rounding only, on an uneven mesh."""
    tr_hs = problems["hermite-simpson"].transcription
    tr_t = problems["trapezoidal"].transcription
    assert isinstance(tr_hs, HermiteSimpson) and isinstance(tr_t, Trapezoidal)
    for tr, f, exact in (
        (tr_hs, lambda s: 2 * s**3 - s**2 + 3, lambda s: s**4 / 2 - s**3 / 3 + 3 * s),
        (tr_t, lambda s: 4 * s - 7, lambda s: 2 * s**2 - 7 * s),
    ):
        s, mid = tr.s, tr.mid_s
        total = tr.quadrature(f(s[:-1]), f(mid), f(s[1:]), tr.h).sum()
        assert total == pytest.approx(exact(s[-1]) - exact(s[0]), rel=1e-9)
    s = tr_t.s
    parabola = tr_t.quadrature(s[:-1] ** 2, None, s[1:] ** 2, tr_t.h).sum()
    assert parabola > s[-1] ** 3 / 3 * (1 + 1e-7)  # the trapezoidal rule over-estimates it


def test_layout_describes_the_decision_vector(problems):
    """Block sizes and offsets of the typed layout cover the NLP's variables exactly once, the
    midpoints only where the scheme has them; a block read back is the one packed."""
    for scheme, problem in problems.items():
        solver, fns = problem.solvers.get(("gear_ratio",))
        layout = fns.layout
        assert layout.midpoints == (scheme == "hermite-simpson")
        n_w = sum(rows * cols for _, rows, cols in layout.blocks()) + layout.n_free
        lbx, _ = problem.transcription.bounds(layout, ("gear_ratio",), {"gear_ratio": (5, 10)})
        assert n_w == len(lbx) == solver.size_in("x0")[0]
        assert len(fns.lbg) == solver.size_in("lbg")[0]
        assert layout.n_points == layout.n_nodes + (layout.N if layout.midpoints else 0)
        w = np.arange(n_w, dtype=float)
        X = layout.block(w, "X")
        assert X.shape == (layout.nx, layout.n_nodes)
        assert X[0, 1] == layout.offset("X") + layout.nx  # column-major, as packed
        assert layout.block(w, "U")[0, 0] == layout.offset("U") == layout.nx * layout.n_nodes


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(linear_solver="ma57"), "linear_solver = 'ma57'; expected one of 'mumps', 'spral'"),
        (dict(hessian="bfgs"), "hessian = 'bfgs'; expected one of 'exact', 'limited-memory'"),
        (dict(mu_strategy="probing"), "mu_strategy = 'probing'; expected one of 'monotone', "
                                      "'adaptive'"),
        (dict(threads=0), "threads = 0; expected an integer >= 1"),
    ],
)
def test_solver_options_name_the_allowed_values(kwargs, message):
    with pytest.raises(ProblemError) as err:
        SolverOptions(**kwargs)
    assert str(err.value) == message


def test_an_unknown_solver_option_is_refused_by_name(oval):
    with pytest.raises(TypeError, match="unexpected keyword argument 'linear_sovler'"):
        fm.LapTimeProblem(fm.load_vehicle(), oval, linear_sovler="spral")


def test_the_qss_guess_is_the_designs_own_lap(problems, oval):
    """A cold start's QSS lap is that of the car with the design applied (against the QSS
    solver called on that car directly, to rounding), not the preset's; the preset's own
    design keeps the preset's envelope object (so its laps do not move)."""
    from fullmodel.qss import qss_lap

    problem = problems["hermite-simpson"]
    layout = problem.solvers.get(())[1].layout
    preset = problem.model.params({})
    short = problem.model.params({"gear_ratio": 4.5})
    _, qss_short = problem.guesses.qss(layout, short)
    _, qss_preset = problem.guesses.qss(layout, preset)
    car = problem.vehicle
    direct = qss_lap(fm.apply_design(car, {"gear_ratio": 4.5}), oval, s=problem.s)
    assert qss_short.lap_time_s == pytest.approx(direct.lap_time_s, rel=1e-12)
    assert qss_preset.lap_time_s == pytest.approx(qss_lap(car, oval, s=problem.s).lap_time_s,
                                                  rel=1e-12)
    assert abs(qss_short.lap_time_s - qss_preset.lap_time_s) > 1e-3
    assert problem.guesses.vehicle_at(preset)[0] is car
