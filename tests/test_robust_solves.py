"""Solves that stall end early, move down the start ladder, stay inside one trial's time limit,
and leave every IPOPT run they made in the result, the stored solve and the campaign table."""

from __future__ import annotations

import json
import math
import time

import casadi as ca
import numpy as np
import pytest
from specs import campaign_spec

import fullmodel as fm
from campaigns.evaluator import LapTimeEvaluator
from campaigns.folder import CampaignFolder
from campaigns.spec import load_spec
from campaigns.table import attempt_log
from explore import SolveFailed
from fullmodel import watch as watch_module
from fullmodel.watch import STALL_WINDOW, AttemptWatch, stall_cap


def _feed(w: AttemptWatch, values) -> list[int]:
    """Call the watch as IPOPT would, with objective ``values`` (x, g, multipliers empty)."""
    names = ca.nlpsol_out()
    out = []
    for f in values:
        arg = [np.zeros((0, 1))] * len(names)
        arg[names.index("f")] = np.array([[f]])
        out.append(int(w.eval(arg)[0]))
    return out


def test_watch_stops_a_stalled_objective_a_run_past_its_cap_and_one_past_its_deadline():
    """An objective cycling within 2e-8 of a 48 s lap (the measured stall) is stopped once it
    has been unchanged for STALL_WINDOW iterations; a converging objective (halving its
    distance to the lap each iteration, the last iterations of a healthy run) is not stopped
    before it is converged to 1e-12; the cap and the deadline stop whatever the objective."""
    w = AttemptWatch(0, 0, 0)
    w.arm(math.inf, 10**6)
    lap = 48.3468
    cycling = [lap + 1e-3 * 0.5**k for k in range(10)] + [
        lap + 2e-8 * (-1) ** k for k in range(200)
    ]
    stops = _feed(w, cycling)
    first = stops.index(1)
    # the cycle starts at index 10; 1e-3 * 0.5^9 = 2e-6 is still a move at index 9
    assert 10 + STALL_WINDOW - 1 <= first <= 10 + STALL_WINDOW + 10
    assert w.reason.startswith("stall: objective unchanged")

    w.arm(math.inf, 10**6)
    converging = [lap + 1.0 * 0.5**k for k in range(45)]  # 0.5^45 = 3e-14
    assert not any(_feed(w, converging))
    assert w.reason is None

    w.arm(math.inf, 5)  # the first call is IPOPT's iteration 0: iteration 6 is past the cap
    assert _feed(w, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]) == [0, 0, 0, 0, 0, 0, 1]
    assert w.reason == "stall: past 5 iterations"
    w.arm(0.0, 10**6)  # a deadline in the past
    assert _feed(w, [1.0]) == [1]
    assert w.reason.startswith("deadline")


def test_stall_cap_is_a_few_times_the_typical_cold_count():
    assert stall_cap([], 1500) == 1500  # nothing seen yet: IPOPT's own limit
    assert stall_cap([30, 40, 50], 1500) == 160
    assert stall_cap([10, 12], 1500) == 100  # never below the floor
    assert stall_cap([500], 300) == 300


@pytest.fixture(scope="module")
def short_problem():
    problem = fm.LapTimeProblem(
        fm.load_vehicle(), "chicane-short", design_variables=("gear_ratio",), spacing=20.0
    )
    first = problem.solve({"gear_ratio": 7.0})
    assert first.success
    return problem, first


def test_a_solve_that_stalls_on_every_rung_records_each_and_fails(short_problem, monkeypatch):
    """With the cold cap forced to 3 iterations every cold run stalls: a far design's solve
    (``fallback``: the caller has a start of its own after it, so the last run is capped too)
    tries the QSS guess, then the far neighbour's trajectory, and fails, with both runs in
    its attempts (start, status, the watch's reason, iterations). Without ``fallback`` the
    last run may go on to IPOPT's own limit, and here it solves."""
    problem, first = short_problem
    monkeypatch.setattr(watch_module, "STALL_FACTOR", 0)
    monkeypatch.setattr(watch_module, "STALL_FLOOR", 3)
    # 11.5 is 56% of gear_ratio's catalogue range from 7.0: too far for a warm start
    r = problem.solve({"gear_ratio": 11.5}, warm_start=first, fallback=True)
    assert not r.success
    assert [a["start"] for a in r.attempts] == ["qss", "neighbour"]
    for a in r.attempts:
        assert a["status"] == "User_Requested_Stop"
        assert a["stopped"] == "stall: past 3 iterations"
        assert a["iterations"] <= 4
    assert r.iterations == sum(a["iterations"] for a in r.attempts)
    last = problem.solve({"gear_ratio": 11.5}, warm_start=first)
    assert last.success and [a["start"] for a in last.attempts] == ["qss", "neighbour"]
    assert last.attempts[1]["stopped"] is None


def test_one_time_limit_bounds_every_attempt_of_a_solve(short_problem):
    """A solve given less time than one run needs stops at its deadline, and the ladder does
    not start another rung after it (a far neighbour is given, so one was available)."""
    problem, first = short_problem
    r = problem.solve({"gear_ratio": 11.0}, warm_start=first, time_limit_s=1e-3)
    assert not r.success
    assert len(r.attempts) == 1
    assert r.attempts[0]["stopped"].startswith("deadline")


def test_a_trial_retries_from_a_coarser_mesh_within_its_limit_and_keeps_every_run(
    tmp_path, monkeypatch
):
    """The loop's retry (attempt 1) of a failed trial starts from a solve on a mesh twice as
    coarse; both attempts' IPOPT runs are in the trial's attributes (with their layer), in
    the stored solve and in the table's attempt log; and a retry with less than 10% of the
    trial's time limit left is not started."""
    spec = load_spec_text(tmp_path, campaign_spec(
        "robust", solves=2, design={"gear_ratio": [6.0, 10.0]},
        evaluator={"time_limit_s": 300}))
    folder = CampaignFolder.create_or_open(spec, tmp_path / "run")
    ev = LapTimeEvaluator(spec, folder)
    monkeypatch.setattr(watch_module, "STALL_FACTOR", 0)
    monkeypatch.setattr(watch_module, "STALL_FLOOR", 3)
    stem = folder.solve_stem(0)
    attrs: dict = {}
    problem = ev.problem_for({})
    problem._cold_iterations.append(30)  # a cold solve has been seen: the cap applies
    with pytest.raises(SolveFailed, match="User_Requested_Stop"):
        ev.solve({"gear_ratio": 8.0}, attempt=0, stem=stem, attrs=attrs)
    monkeypatch.setattr(watch_module, "STALL_FLOOR", 100)  # the retry may run normally
    ev.solve({"gear_ratio": 8.0}, attempt=1, stem=stem, attrs=attrs)
    runs = attrs["ipopt_attempts"]
    layers = [r["layer"] for r in runs]
    assert layers[0] == 0 and layers[-1] == 1 and layers == sorted(layers)
    assert runs[0]["stopped"] == "stall: past 3 iterations"
    assert any(r.get("mesh") == "coarse" and r["layer"] == 1 for r in runs)
    assert runs[-1]["status"] == "Solve_Succeeded"
    stored = json.loads((folder.root / attrs["artifact"]).read_text())
    assert stored["trial_attempts"] == runs  # the stored solve keeps both attempts' runs
    log = attempt_log(runs)
    assert log.count(";") == len(runs) - 1 and "/coarse" in log and "[stall: past 3" in log

    # a retry with 5% of the limit left is refused at once, naming what is left
    stem2 = folder.solve_stem(1)
    ev._trial = (stem2, time.monotonic() - 0.95 * 300, [])  # attempt 0 took 95% of it
    with pytest.raises(SolveFailed, match="no retry: 15 s of the trial's 300 s limit left"):
        ev.solve({"gear_ratio": 9.0}, attempt=1, stem=stem2, attrs={})


def load_spec_text(tmp_path, text):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return load_spec(path)
