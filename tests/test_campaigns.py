"""Campaigns: spec validation, folders, the SIGKILL-and-resume contract, surrogates, what-if,
reports and export."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState
from specs import campaign_spec

from campaigns.campaign import export_campaign, train_surrogates
from campaigns.errors import CampaignError
from campaigns.folder import CampaignFolder
from campaigns.spec import load_spec, preset_specs
from campaigns.whatif import whatif
from campaigns.worker import distributions_of


def write(tmp_path, text, name="c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def spec_text(name="t", solves=4, **replace):
    text = campaign_spec(name, solves=solves, evaluator={"time_limit_s": 300}, seed=1,
                         n_startup=3)
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def tree_digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.mark.parametrize("change, message", [
    ({'workers = 1': 'workers = 1\nwokers = 2'}, "top level: unknown field 'wokers'"),
    ({'spacing = 20.0': 'spacing = 20.0\nspacng = 3'}, "[evaluator]: unknown field 'spacng'"),
    ({'gear_ratio = [4.0, 12.0]': 'gear_ratio = [2.0, 12.0]'},
     "design.gear_ratio: [2, 12] - lies outside the catalogue's physical range [4, 12]"),
    ({'cpsr = [1.5, 6.0]': 'cpsr = [5.0, 2.0]'},
     "design.cpsr: `low < high` must hold, but got low=5, high=2"),
    ({'cpsr = [1.5, 6.0]': 'cspr = [1.5, 6.0]'}, "design.cspr: unknown design variable"),
    ({'name = "chicane-short"': 'file = "nowhere.csv"'}, "track.file:"),
    ({'name = "chicane-short"': 'name = "chicane-shrt"'}, "track.name:"),
    ({'solves = 4': 'solves = 0'}, "budget.solves: expected a finite number >= 1, got 0"),
    ({'name = "random"': 'name = "annealing"'}, "sampler.name: expected one of"),
    # the scalar fields of the declared table (campaigns.spec.OPTIONS), one per kind of check
    ({'spacing = 20.0': 'spacing = 20.0\nscheme = "rk4"'},
     "evaluator.scheme: expected one of ['hermite-simpson', 'trapezoidal'], got 'rk4'"),
    ({'spacing = 20.0': 'spacing = 20.0\nlease_s = 1'},
     "evaluator.lease_s: expected a finite number >= 2.0, got 1.0"),
    ({'spacing = 20.0': 'spacing = 20.0\ncoarse_to_fine = "no"'},
     "evaluator.coarse_to_fine: expected true or false, got 'no'"),
    ({'spacing = 20.0': 'spacing = 20.0\nmax_iter = 2.5'},
     "evaluator.max_iter: expected an integer, got 2.5"),
    ({'n_startup = 3': 'n_startup = 1'}, "sampler.n_startup: expected a finite number >= 2, got 1"),
    ({'workers = 1': 'workers = 0'}, "workers: expected a finite number >= 1, got 0"),
    ({'n_startup = 3': 'n_startup = 3\n[storage]\nurl = 5'},
     "storage.url: expected a string, got 5"),
    ({'n_startup = 3': 'n_startup = 3\n[refine]\ntop = -1'},
     "refine.top: expected a finite number >= 0, got -1"),
    ({'seed = 1': 'seed = 1\nfidelities = ["full", "qss"]'},
     "sampler.fidelities: expected cheap to costly, each once, ending with 'full', got "
     "['full', 'qss']"),
    ({'seed = 1': 'seed = 1\nfidelities = ["qss", "coarse", "full"]'},
     "sampler.fidelities: expected at most one cheap fidelity before 'full'"),
    ({'seed = 1': 'seed = 1\nfidelities = ["fast", "full"]'},
     "sampler.fidelities: unknown fidelity 'fast'"),
    ({'seed = 1': 'seed = 1\nfidelities = ["qss", "full"]'},
     "sampler.fidelities: a cheap fidelity needs sampler 'surrogate', got 'random'"),
    ({'seed = 1': 'seed = 1\nstartup = "lhs"'},
     "sampler.startup: expected one of ['auto', 'random', 'sobol'], got 'lhs'"),
    ({'seed = 1': 'seed = 1\nstartup = "sobol"'},
     "sampler.startup: a start-up design needs sampler 'surrogate' or 'gp' (the others draw "
     "their own), got sampler 'random'"),
    ({'seed = 1': 'seed = 1\nfidelities = "qss"'},
     "sampler.fidelities: expected a list of names from ['qss', 'coarse', 'full'], got 'qss'"),
])
def test_spec_errors_name_the_field(tmp_path, change, message):
    path = write(tmp_path, spec_text(**change))
    with pytest.raises(CampaignError) as exc:
        load_spec(path)
    text = str(exc.value)
    assert message in text and "\n" not in text
    assert str(path) in text or "does not exist" in text


@pytest.mark.parametrize("sampler, startup, sobol", [
    ("surrogate", None, True), ("surrogate", "sobol", True), ("gp", "sobol", True),
    ("surrogate", "random", False), ("gp", None, False)])
def test_sobol_startup_reaches_the_campaign_sampler(tmp_path, sampler, startup, sobol):
    """``[sampler] startup = "sobol"`` (the surrogate's default, ``"auto"``) gives the campaign's
    surrogate sampler, and Optuna's GPSampler through the claiming wrapper, a scrambled Sobol
    start-up: the first 8 designs put exactly one point in each eighth of every variable's
    range (a property of the first 2^3 points of a scrambled Sobol sequence, which 8 uniform
    random points have with probability 8!/8^8 ~ 0.24% per variable, ~1e-8 for all three).
    ``"random"``, and GPSampler by default, keep uniform random draws."""
    from campaigns.worker.sampling import make_campaign_sampler

    line = "" if startup is None else f'\nstartup = "{startup}"'
    spec = load_spec(write(tmp_path, spec_text(**{
        'name = "random"': f'name = "{sampler}"',
        'seed = 1': f'seed = 1{line}\nn_startup = 8', 'n_startup = 3\n': ''})))
    assert spec.startup == (startup or "auto")
    dists = distributions_of(spec)
    study = optuna.create_study(sampler=make_campaign_sampler(spec))
    U = np.array([[(t.params[n] - d.low) / (d.high - d.low) for n, d in dists.items()]
                  for t in (study.ask(dists) for _ in range(8))])
    stratified = [sorted(np.floor(column * 8).astype(int)) == list(range(8)) for column in U.T]
    assert all(stratified) if sobol else not all(stratified)


def test_every_preset_loads():
    presets = preset_specs()
    assert {"demo", "paper-powertrain-onboard", "paper-powertrain-inwheel", "paper-mass-centre",
            "paper-two-motor-pairs", "paper-antiroll", "paper-all-14",
            "paper-table3-unsprung-mass", "paper-table4-unsprung-inertia"} <= set(presets)
    for path in presets.values():
        spec = load_spec(path)
        assert spec.solves >= 1
    t3 = load_spec(presets["paper-table3-unsprung-mass"])
    assert t3.grid_points()[1] == {"unsprung_mass_front": 15.0, "unsprung_mass_rear": 17.0}
    assert len(load_spec(presets["paper-all-14"]).design) == 14


def test_bad_storage_and_foreign_folder_change_nothing(tmp_path):
    spec = load_spec(write(tmp_path, spec_text(name="a")))
    with pytest.raises(CampaignError, match="cannot be reached"):
        CampaignFolder.create_or_open(spec, tmp_path / "x",
                                      storage_url="sqlite:////no/such/dir/db.sqlite")
    assert not (tmp_path / "x").exists()  # nothing left behind
    CampaignFolder.create_or_open(spec, tmp_path / "a")
    before = tree_digest(tmp_path / "a")
    other = load_spec(write(tmp_path, spec_text(name="b"), "b.toml"))
    with pytest.raises(CampaignError, match="belongs to campaign 'a', not 'b'"):
        CampaignFolder.create_or_open(other, tmp_path / "a")
    changed = load_spec(write(tmp_path, spec_text(name="a", **{"spacing = 20.0":
                                                               "spacing = 10.0"}), "a2.toml"))
    with pytest.raises(CampaignError, match="another vehicle, track, design box or evaluator"):
        CampaignFolder.create_or_open(changed, tmp_path / "a")
    with pytest.raises(CampaignError, match="not a campaign folder"):
        CampaignFolder.open(tmp_path)
    assert tree_digest(tmp_path / "a") == before


def _analytic(p):
    """Synthetic lap time over the unit box: gear ratio dominates, cpsr matters little."""
    g = (p["gear_ratio"] - 4.0) / 8.0
    n = (p["base_speed_rpm"] - 3000.0) / 9000.0
    c = (p["cpsr"] - 1.5) / 4.5
    v = 15.0 + 2.0 * (g - 0.4) ** 2 + 0.5 * (n - 0.6) ** 2 + 0.02 * c
    grad = {"gear_ratio": 4.0 * (g - 0.4) / 8.0, "base_speed_rpm": 1.0 * (n - 0.6) / 9000.0,
            "cpsr": 0.02 / 4.5}
    return v, grad


def _add_analytic_trials(study, dists, n: int, seed: int) -> None:
    """``n`` solved trials of :func:`_analytic` at uniform random designs."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        p = {"base_speed_rpm": rng.uniform(3000, 12000), "cpsr": rng.uniform(1.5, 6.0),
             "gear_ratio": rng.uniform(4.0, 12.0)}
        v, g = _analytic(p)
        study.add_trial(optuna.trial.create_trial(
            params=p, distributions={k: dists[k] for k in p}, value=v,
            user_attrs={"gradient": g, "status": "Solve_Succeeded"},
            system_attrs={"constraints:violation": 0.0, "chicane:proposal": "random"}))


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """A campaign folder filled with analytic results (no solves), surrogates trained."""
    tmp = tmp_path_factory.mktemp("syn")
    spec = load_spec(write(tmp, spec_text(name="syn", solves=40) + "\n[surrogate]\nhidden = 32\n"))
    folder = CampaignFolder.create_or_open(spec, tmp / "syn")
    study = optuna.load_study(study_name="syn", storage=folder.storage())
    _add_analytic_trials(study, distributions_of(spec), 40, seed=0)
    validation = train_surrogates(folder, study)
    return folder, study, validation


def test_surrogates_are_not_trained_again_on_the_same_data(synthetic, capsys):
    folder, study, validation = synthetic
    capsys.readouterr()
    again = train_surrogates(folder, study)
    assert "up to date (40 feasible solves" in capsys.readouterr().out
    assert again == validation  # the stored validation, the models untouched
    # the digest is the data's: one result more changes it (not trained here: a fixture)
    from campaigns.campaign import _training_digest
    from campaigns.table import training_frame, trials_frame

    data = training_frame(trials_frame(study, folder.spec), folder.spec)
    assert _training_digest(data) == validation["data_digest"]
    assert _training_digest(data.iloc[1:]) != validation["data_digest"]


def test_surrogate_and_whatif_on_a_known_function(synthetic):
    folder, study, validation = synthetic
    assert validation["r2"] > 0.95  # smooth 3-D quadratic, 40 points with gradients
    best = whatif(folder.root)
    # the default delta is against the best lap solved (the study's best value), the other one
    # against the surrogate's prediction at that design
    assert best["best_lap_time_s"] == study.best_value
    assert best["delta_to_best_s"] == pytest.approx(best["lap_time_s"] - study.best_value)
    # the same design on both rows of one batch: the GEK's BLAS products may round the two rows
    # differently (6e-11 s measured with the Matern-5/2 GEK), far below any lap difference
    assert best["delta_to_predicted_best_s"] == pytest.approx(0.0, abs=1e-9)
    assert abs(best["delta_to_best_s"]) < 3 * validation["rmse"]  # the model's error there
    assert "warning" not in best  # R2 > 0.9: no warning
    assert set(best) >= {"lap_time_s", "lap_time_std_s", "p_feasible", "delta_to_best_s"}
    q = {"base_speed_rpm": 8400.0, "cpsr": 3.0, "gear_ratio": 7.2}  # the analytic optimum
    out = whatif(folder.root, **q)
    assert out["lap_time_s"] == pytest.approx(_analytic(q)[0], abs=0.02)
    assert out["delta_to_best_s"] <= 0.01  # at least as good as the best sample, to noise
    far = whatif(folder.root, gear_ratio=12.0)
    assert far["delta_to_best_s"] > 0.2  # 2 * (1 - 0.4)^2 - ... : clearly worse
    with pytest.raises(CampaignError, match="'gear_ration' is not a design variable.*"
                                            "'gear_ratio'"):
        whatif(folder.root, gear_ration=8.0)
    with pytest.raises(CampaignError, match=r"'gear_ratio' = 20 lies outside the range \[4, 12\]"):
        whatif(folder.root, gear_ratio=20.0)


def test_report_surrogates_learn_from_a_bounded_random_subset(synthetic, tmp_path, monkeypatch):
    """The report's surrogates cost more with every solve (the exact GPs as n^3), so beyond
    REGRESSION_ROWS_MAX feasible solves they learn from a seeded random subset, and the
    cross-validation says so. The limit lowered to 25 rows on the 40 analytic
    results: the model is still good (the smooth 3-D quadratic, R2 > 0.95 as with all 40)."""
    import campaigns.campaign as campaign_module
    from campaigns.report import write_report

    folder, study, _ = synthetic
    capped = CampaignFolder.create_or_open(folder.spec, tmp_path / "capped")
    target = optuna.load_study(study_name="syn", storage=capped.storage())
    target.add_trials(study.get_trials(deepcopy=False))
    monkeypatch.setattr(campaign_module, "REGRESSION_ROWS_MAX", 25)
    validation = train_surrogates(capped, target)
    assert validation["n"] == 25 and validation["sampled_from"] == 40
    assert validation["r2"] > 0.95
    assert "a random 25 of 40" in (write_report(capped.root, solve_preset=False)).read_text()


def test_whatif_command_line_json(synthetic):
    folder, _, _ = synthetic
    proc = subprocess.run([sys.executable, "-m", "campaigns.cli", "whatif", str(folder.root),
                           "--set", "gear_ratio=9", "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert {"lap_time_s", "lap_time_std_s", "p_feasible"} <= set(out)
    assert out["design"]["gear_ratio"] == 9.0
    # what makes a what-if answer quick is that it needs neither torch nor CasADi: assert that
    # (wall time itself is not asserted: machines are noisy)
    code = ("import sys; from campaigns.whatif import whatif; "
            f"whatif({str(folder.root)!r}, gear_ratio=9.0); "
            "print(sorted(m for m in ('torch', 'casadi', 'sklearn', 'optuna') "
            "if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    # torch only when cross-validation chose a model other than the ensemble (documented)
    import ast

    loaded = ast.literal_eval(proc.stdout.strip())  # a printed list of names
    assert "casadi" not in loaded and "optuna" not in loaded, loaded
    assert ("torch" in loaded) == (out["surrogate"] != "deep-ensemble"), (loaded, out)


def test_report_and_export(synthetic):
    from campaigns.report import write_report

    folder, study, _ = synthetic
    page = write_report(folder.root, solve_preset=False)
    text = page.read_text()
    for word in ("fANOVA", "Sobol", "Local sensitivities", "Partial dependence",
                 "cross-validation", "commit"):
        assert word in text, word
    imp = json.loads((page.parent / "importance.json").read_text())
    st = {k: v["ST"] for k, v in imp["sobol"].items()}
    # Analytic total indices ordering: gear_ratio >> base_speed_rpm >> cpsr.
    assert st["gear_ratio"] > st["base_speed_rpm"] > st["cpsr"]
    assert max(imp["fanova"], key=lambda n: imp["fanova"][n]["importance"]) == "gear_ratio"
    # the two methods on the same rows of a function whose order is known: they agree, and
    # the report says so (one story, not two tables that contradict each other unremarked)
    assert "agree on the order of the variables that matter: gear_ratio, base_speed_rpm" in text
    assert all(v["lo90"] <= v["hi90"] for v in imp["fanova"].values())
    csv = export_campaign(folder.root)
    import pandas as pd

    df = pd.read_csv(csv)
    assert len(df) == 40 and "dlap_time/dgear_ratio" in df.columns
    assert (page.parent / "convergence.png").is_file()


def test_report_in_a_real_browser(synthetic):
    """Headless Chromium opens the report: every image decodes, no link leaves the report
    folder, a screenshot is written next to it. CI installs Debian's chromium; without it the
    test is skipped (a local machine may lack it)."""
    from campaigns.browser import check_report, find_chromium
    from campaigns.report import write_report

    if find_chromium() is None:
        pytest.skip("no Chromium on this machine (Debian: apt-get install chromium)")
    folder, _, _ = synthetic
    page = write_report(folder.root, solve_preset=False)
    out = check_report(page)
    n_img = page.read_text().count("<img ")
    assert n_img >= 2 and out["images"] == n_img, out  # the browser saw every <img>
    assert out["broken"] == [], out
    assert out["outside"] == [], out
    assert out["screenshot"].parent == page.parent
    assert out["screenshot"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(page.parent.glob(".*browser-check*"))  # the probe copy is gone
    # the check can fail: a missing image is reported as broken
    (page.parent / "convergence.png").rename(page.parent / "moved.png")
    try:
        assert check_report(page)["broken"] == ["convergence.png"]
    finally:
        (page.parent / "moved.png").rename(page.parent / "convergence.png")


def test_grid_presets_queue_their_points_in_order(tmp_path):
    spec = load_spec(preset_specs()["paper-table3-unsprung-mass"])
    folder = CampaignFolder.create_or_open(spec, tmp_path / "t3")
    trials = optuna.load_study(study_name=spec.name, storage=folder.storage()).get_trials()
    assert [t.state for t in trials] == [TrialState.WAITING] * 4
    assert spec.solves == 4
    fixed = [t.system_attrs["fixed_params"] for t in trials]  # queued, not yet asked
    got = [(p["unsprung_mass_front"], p["unsprung_mass_rear"]) for p in fixed]
    assert got == [(11.0, 13.0), (15.0, 17.0), (19.0, 21.0), (23.0, 25.0)]  # Table III rows


def test_fidelities_default_keeps_the_fingerprint_and_a_cheap_one_changes_it(tmp_path):
    """Campaigns created before ``[sampler] fidelities`` existed must resume: the default
    (full only) leaves the fingerprint as it was; a cheap fidelity is a different campaign."""
    plain = load_spec(write(tmp_path, spec_text(name="f"), "a.toml"))
    explicit = load_spec(write(tmp_path, spec_text(
        name="f", **{'seed = 1': 'seed = 1\nfidelities = ["full"]'}), "b.toml"))
    cheap = load_spec(write(tmp_path, spec_text(
        name="f", **{'name = "random"': 'name = "surrogate"',
                     'seed = 1': 'seed = 1\nfidelities = ["qss", "full"]'}), "c.toml"))
    surrogate = load_spec(write(tmp_path, spec_text(
        name="f", **{'name = "random"': 'name = "surrogate"'}), "d.toml"))
    assert plain.fingerprint() == explicit.fingerprint()
    assert plain.cheap_fidelity is None and cheap.cheap_fidelity == "qss"
    assert cheap.fingerprint() != surrogate.fingerprint()


def test_a_journal_with_an_unterminated_last_line_is_trimmed_when_opened(tmp_path, caplog):
    """A last line without its newline is a write that never completed (a machine that lost
    power; older versions on a full disk): opening the journal drops it, with a warning, so
    that the next append is not glued to it; the complete lines stay."""
    from campaigns.storage import open_storage

    study = optuna.create_study(study_name="j", storage=open_storage("", tmp_path))
    study.optimize(lambda t: t.suggest_float("x", 0.0, 1.0), n_trials=3)
    path = tmp_path / "study.journal"
    whole = path.read_bytes()
    with open(path, "ab") as fh:
        fh.write(b'{"op_code": 4, "worker_id": "torn')
    with caplog.at_level("WARNING"):
        storage = open_storage("", tmp_path)
    assert path.read_bytes() == whole
    assert "unterminated last line" in caplog.text
    again = optuna.load_study(study_name="j", storage=storage)
    again.set_user_attr("after", 1)
    reread = optuna.load_study(study_name="j", storage=open_storage("", tmp_path))
    assert [t.value for t in reread.trials] == [t.value for t in study.trials]
    assert reread.user_attrs == {"after": 1}


def _running_trial(study, params):
    from optuna.distributions import FloatDistribution

    t = study.ask({k: FloatDistribution(0.0, 1.0) for k in params} if params else None)
    for k, v in params.items():
        study._storage.set_trial_param(t._trial_id, k, v, FloatDistribution(0.0, 1.0))
    return study._storage.get_trial(t._trial_id)


def _interrupt_in_a_row(study, first, kinds):
    """Interrupt ``first`` and then each queued copy of its design, one per item of ``kinds``
    (True: a crash of the solver process, False: the worker died, None: stop with the copy
    running); returns the interrupted trials."""
    from optuna.distributions import FloatDistribution

    from campaigns.worker.leases import fail_and_requeue

    trials, t = [], first
    for i, crashed in enumerate(kinds):
        if crashed is None:
            break
        assert fail_and_requeue(study, t, "solver crashed" if crashed else "worker died",
                                crashed=crashed)
        assert not fail_and_requeue(study, t, "worker died")  # already FAIL: no second copy
        trials.append(t)
        waiting = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
        if not waiting:
            break
        assert len(waiting) == 1
        redo = study.ask({k: FloatDistribution(0.0, 1.0) for k in "ab"})  # pops the copy
        t = study._storage.get_trial(redo._trial_id)
        assert t.user_attrs["redo"] == i + 1 and t.params == {"a": 0.25, "b": 0.5}
        assert t.user_attrs["retry_of"] == trials[-1].number
        assert t.user_attrs["crashes"] == sum(kinds[:i + 1])
    return trials


def test_an_interrupted_design_is_requeued_once_per_interruption_within_its_limits():
    """A failed trial's design is queued again exactly once (a second reaper of the same
    trial finds it finished and backs off), the copy carries ``retry_of`` and its depths, and
    the design stops being queued after ``MAX_DESIGN_CRASHES`` crashes of its solver (a design
    that crashes its solver every time must not be tried for ever) or ``MAX_REDO``
    interruptions of any kind. Worker deaths say nothing about the design and do not count
    toward the crash limit: the 2-hour soak charged a design that random worker kills had
    interrupted 4 times in a row when both limits were one limit of 3."""
    from campaigns.worker.leases import MAX_DESIGN_CRASHES, MAX_REDO

    assert MAX_DESIGN_CRASHES < MAX_REDO
    cases = {
        "crashes": [True] * (MAX_DESIGN_CRASHES + 2),
        "deaths": [False] * (MAX_REDO + 2),
        # deaths between the crashes do not reset the count: they are all one run of the design
        "mixed": [False, True] * (MAX_DESIGN_CRASHES + 2),
    }
    stops_after = {"crashes": MAX_DESIGN_CRASHES + 1, "deaths": MAX_REDO + 1,
                   "mixed": 2 * MAX_DESIGN_CRASHES + 2}
    for name, kinds in cases.items():
        study = optuna.create_study()
        trials = _interrupt_in_a_row(study, _running_trial(study, {"a": 0.25, "b": 0.5}), kinds)
        assert len(trials) == stops_after[name], name
        assert not study.get_trials(deepcopy=False, states=(TrialState.WAITING,)), name
        last = study.trials[-1]
        assert last.user_attrs["requeued"] is False, name
        assert all(t.user_attrs["requeued"] is True for t in study.trials[:-1]), name
    # more worker deaths than the old single limit of 3, then a completed solve
    study = optuna.create_study()
    trials = _interrupt_in_a_row(study, _running_trial(study, {"a": 0.25, "b": 0.5}),
                                 [False] * 4 + [None])
    assert len(trials) == 4 and study.trials[-1].state == TrialState.RUNNING
    assert study.trials[-1].user_attrs == {"retry_of": trials[-1].number, "redo": 4,
                                           "crashes": 0}


def test_budget_counts_solves_not_lost_asks_or_interruptions():
    """What counts against the budget: completed, running and failed solves; not a trial
    that was asked but never given a design (its reply lost), not an interrupted trial whose
    design was queued again, not a result found corrupt."""
    from campaigns.worker import budget_used
    from campaigns.worker.leases import fail_and_requeue

    study = optuna.create_study()
    done = _running_trial(study, {"a": 0.1})
    study.tell(done.number, 1.0)
    failed = _running_trial(study, {"a": 0.2})
    study.tell(failed.number, state=TrialState.FAIL)  # the design's own failure: counts
    _running_trial(study, {"a": 0.3})  # running: counts
    lost = _running_trial(study, {})  # asked, reply lost, reaped without a design
    assert fail_and_requeue(study, lost, "trial was asked but never claimed (lost reply)")
    killed = _running_trial(study, {"a": 0.4})
    assert fail_and_requeue(study, killed, "worker died")  # re-queued: the copy counts later
    assert budget_used(study) == 3
    assert budget_used(study, corrupt={str(done.number): "checksum"}) == 2


def test_an_ask_lost_after_its_params_were_stored_is_never_charged_to_the_budget():
    """A storage outage can cut an ask after Optuna stored some of the params (a chaos soak:
    completed 157 against a budget of 159). The worker that asked fails its orphan as
    ``unsolved``; nothing was solved for it, so it counts neither against the budget nor as a
    failure, whatever params it carries."""
    from optuna.distributions import FloatDistribution

    from campaigns.folder import was_redone
    from campaigns.worker import budget_used
    from campaigns.worker.leases import fail_and_requeue

    study = optuna.create_study()
    asked = study.ask()
    frozen = study._storage.get_trial(asked._trial_id)  # what before_trial saw: no params
    asked.suggest_float("a", 0.0, 1.0)  # stored; then the outage cut the ask
    assert budget_used(study) == 1
    assert fail_and_requeue(study, frozen, "trial was asked, but the reply was lost",
                            requeue=False, unsolved=True)
    t = study.trials[asked.number]
    assert t.state == TrialState.FAIL and t.params and was_redone(t)
    assert budget_used(study) == 0
    # a FAIL of a solved design still counts
    other = study.ask({"a": FloatDistribution(0.0, 1.0)})
    study.tell(other, state=TrialState.FAIL)
    assert budget_used(study) == 1


def test_a_popped_queued_design_whose_ask_was_lost_is_queued_again_as_it_was():
    """An ask that popped a queued (re-queued) design and lost its reply leaves a RUNNING
    trial without params; failing it queues the design again with its provenance, instead
    of losing it."""
    from optuna.distributions import FloatDistribution

    from campaigns.worker.leases import fail_and_requeue

    study = optuna.create_study()
    study.enqueue_trial({"a": 0.75}, user_attrs={"retry_of": 7, "redo": 1, "crashes": 1})
    popped = study.ask()  # no distributions: popped, never given its params
    frozen = study._storage.get_trial(popped._trial_id)
    assert frozen.params == {}
    assert fail_and_requeue(study, frozen, "trial was asked, but the reply was lost")
    again = study.ask({"a": FloatDistribution(0.0, 1.0)})
    assert again.params == {"a": 0.75}
    assert again.user_attrs == {"retry_of": 7, "redo": 1, "crashes": 1}


def test_a_best_design_already_optimal_in_the_box_is_not_refined():
    """First-order optimality on the box: every free variable on a bound that its gradient
    pushes against. A refinement from there can only return the same design, which would be
    a second trial of it (seen as trials 8 and 19 identical after a resume)."""
    from campaigns.campaign import _optimal_in_box

    bounds = {"a": (0.0, 1.0), "b": (2.0, 6.0)}

    def trial(params, grad):
        return optuna.trial.create_trial(
            params=params, distributions={k: optuna.distributions.FloatDistribution(*bounds[k])
                                          for k in params},
            value=1.0, user_attrs={"gradient": grad})

    free = ["a", "b"]
    assert _optimal_in_box(trial({"a": 0.0, "b": 6.0}, {"a": 0.3, "b": -2.0}), free, bounds)
    # one variable inside the box, or a gradient pointing into it: the refinement can gain
    assert not _optimal_in_box(trial({"a": 0.0, "b": 5.0}, {"a": 0.3, "b": -2.0}), free, bounds)
    assert not _optimal_in_box(trial({"a": 0.0, "b": 6.0}, {"a": -0.3, "b": -2.0}), free, bounds)
    assert not _optimal_in_box(trial({"a": 0.0, "b": 6.0}, {}), free, bounds)  # no gradient


def test_one_best_lap_everywhere_the_refinement_included_and_marked(tmp_path):
    """A refinement faster than every sampled design: the status header, what-if and the
    report all give its lap (the console summary uses the status's numbers), marked as a
    refinement; before, the status skipped it and the report did not."""
    from campaigns.campaign import campaign_status
    from campaigns.report import write_report

    spec = load_spec(write(tmp_path, spec_text(name="one", solves=12) +
                           "\n[surrogate]\nhidden = 16\n"))
    folder = CampaignFolder.create_or_open(spec, tmp_path / "one")
    study = optuna.load_study(study_name="one", storage=folder.storage())
    dists = distributions_of(spec)
    _add_analytic_trials(study, dists, 12, seed=1)
    best = min(study.trials, key=lambda t: t.value)
    p = {"base_speed_rpm": 8400.0, "cpsr": 1.5, "gear_ratio": 7.2}  # the analytic optimum
    v, g = _analytic(p)
    assert v < best.value
    study.add_trial(optuna.trial.create_trial(
        params=p, distributions={k: dists[k] for k in p}, value=v,
        user_attrs={"gradient": g, "status": "Solve_Succeeded", "refine": True,
                    "refined_from": best.number},
        system_attrs={"constraints:violation": 0.0, "chicane:proposal": "refine"}))
    train_surrogates(folder, study)
    header = campaign_status(folder.root).splitlines()[2]
    assert f"best lap {v:.3f} s (refinement of trial {best.number})" in header
    assert whatif(folder.root)["best_lap_time_s"] == pytest.approx(v, abs=1e-12)
    page = write_report(folder.root, solve_preset=False).read_text()
    assert f"Best lap {v:.3f} s: trial 12 (refine, the final refinement of trial {best.number})" \
        in page
    # the best design has cpsr on its lower bound (1.5): flagged; the accuracy near the optimum
    # is stated beside R2 (13 rows: the best quarter is 4 of them)
    assert "At a bound of the design box: cpsr." in page
    assert "Near the optimum, where a design choice is made" in page
    # the summary comes first and says it all in four lines: the best lap (no preset solved
    # here, so no gain), the bound, the surrogate's trust near the optimum, what matters
    top = page[page.index('<div class="summary">'):page.index("<h2>Provenance")]
    items = top.split("<li>")[1:]
    assert items[0].startswith(f"Best lap {v:.3f} s: trial 12 (refine")
    assert items[1].startswith("At a bound of the box: cpsr")
    assert items[2].startswith("The surrogate&#39;s error near the optimum is")
    assert items[3].startswith("The variables that matter: gear_ratio")


def test_the_report_escapes_what_the_user_wrote_and_says_when_no_surrogate_was_trained(
        tmp_path):
    """The page is rendered by an autoescaping template: a description holding HTML appears
    as text (a test that fails when the template or a section passes user text through as
    markup). The report trains nothing: without the campaign's surrogates it says so at the
    top, and shows no Sobol indices or partial dependence."""
    from specs import campaign_spec

    from campaigns.report import write_report

    text = campaign_spec("esc", solves=12, evaluator={"time_limit_s": 300}, seed=1, n_startup=3,
                         description="<script>alert(1)</script> & <b>bold</b>")
    spec = load_spec(write(tmp_path, text))
    folder = CampaignFolder.create_or_open(spec, tmp_path / "esc")
    study = optuna.load_study(study_name="esc", storage=folder.storage())
    _add_analytic_trials(study, distributions_of(spec), 12, seed=2)
    page = write_report(folder.root, solve_preset=False).read_text()
    assert "<script>" not in page and "<b>bold</b>" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; &lt;b&gt;bold&lt;/b&gt;" in page
    assert "<b>Surrogate not usable:</b> no surrogate was trained for this campaign" in page
    assert "Sobol indices (SALib" not in page and "partial_dependence.png" not in page
    assert not (folder.root / "surrogates" / "lap_time.npz").exists()
