"""Design studies (cosim/studies/tune/, mr-cosim tune) on tiny budgets: seconds, not minutes.

References: a toy objective with a planted optimum (the optimizer must find it), an
uninterrupted run (a resumed one must equal it bit for bit), the exact evaluation count of the
equal-budget rule, and the study's own files read back independently (JSON, TOML).
"""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

from cosim import cli, native
from cosim.studies import tune
from cosim.master.backends import compiled
from cosim.studies import experiments as ex
from cosim.scenarios import scenario as sc

needs_compiler = pytest.mark.skipif(native.c_compiler() is None and not compiled.available(),
                                    reason="no C compiler (CC, cc or gcc on PATH): the study runs on the compiled backend")

TINY = """
    name = "tiny"
    seeds = [3, 4]
    budget = 16
    population = 8
    candidates = 2
    strategies = ["passive", "adaptive"]
    ensemble = "default"
    ensemble_samples = 3

    [[train]]
    label = "noise 1"
    source = "band-limited"
    duration_s = 1.5
    rms_m_per_s2 = 0.5
    seed = 1

    [[validation]]
    label = "noise 2"
    source = "band-limited"
    duration_s = 1.5
    rms_m_per_s2 = 0.5
    seed = 2

    [[test]]
    label = "Kanai-Tajimi"
    source = "kanai-tajimi"
    duration_s = 1.5
    rms_m_per_s2 = 0.5
    seed = 3

    [space.passive]
    "passive_voltage" = [0.0, 2.25, "linear"]

    [space.adaptive]
    "reference.zeta" = [0.02, 2.0, "log"]
    "identification.Gamma[*]" = [1e-4, 1.9, "log"]
"""


def write(folder: Path, text: str = TINY, name: str = "tiny") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def rows_of(folder: Path) -> list:
    lines = (folder / tune.EVALUATIONS_FILE).read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines[1:]]


# -- the optimizer ------------------------------------------------------------------------------------
def test_a_planted_optimum_is_found_with_the_exact_budget():
    target = np.array([0.3, -1.2, 2.5])
    calls = []

    def batch(points):
        calls.append(len(points))
        return [float(np.sum((np.asarray(p) - target) ** 2)) for p in points]

    res = tune.optimize([(-3.0, 3.0)] * 3, batch, budget=1210, population=30, seed=7)
    assert res["evaluations"] == sum(calls) == 30 * (1210 // 30)  # 40 generations of 30 points
    # a smooth bowl: 40 generations of DE/best/1 reach it far closer than the bound (3e-2)
    np.testing.assert_allclose(res["x"], target, atol=3e-2)
    again = tune.optimize([(-3.0, 3.0)] * 3, batch, budget=1210, population=30, seed=7)
    assert again == res  # seeded: the same points, the same result


# -- the spec -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("old, new, key", [
    ('"reference.zeta" = [0.02, 2.0, "log"]', '"reference.zetta" = [0.02, 2.0, "log"]', "reference.zetta"),
    ('"reference.zeta" = [0.02, 2.0, "log"]', '"reference.zeta" = [2.0, 2.0, "log"]', "reference.zeta"),
    ('"reference.zeta" = [0.02, 2.0, "log"]', '"reference.zeta" = [2.0, 0.02, "log"]', "reference.zeta"),
    ('"reference.zeta" = [0.02, 2.0, "log"]', '"reference.zeta" = [-1.0, 2.0, "log"]', "reference.zeta"),
    ('"reference.zeta" = [0.02, 2.0, "log"]', '"reference.zeta" = [0.02, 2.0, "cubic"]', "reference.zeta"),
    ('"identification.Gamma[*]"', '"identification.Gama[*]"', "identification.Gama[*]"),
    ("budget = 16", "budget = 8", "budget"),
    ("population = 8", "population = 4", "population"),  # differential evolution needs 5 at least
    ('strategies = ["passive", "adaptive"]', 'strategies = ["passive", "fuzzy"]', "strategies"),
    ("candidates = 2", 'candidates = 2\ntarget_motion = "noise 9"', "target_motion"),
    ("candidates = 2", "candidates = 2\nmax_J2 = -0.3", "max_J2"),
    ("candidates = 2", 'candidates = 2\nmax_rms_ratio = "low"', "max_rms_ratio"),
    ('label = "noise 1"', 'label = "noise 1"\nwindow_s = 0.0', "window_s"),
])
def test_bad_spec_is_a_one_line_error_naming_file_and_key_and_writes_nothing(tmp_path, old, new, key, capsys):
    text = textwrap.dedent(TINY)
    assert old in text
    path = write(tmp_path, text.replace(old, new), "bad")
    with pytest.raises(tune.StudyError) as info:
        tune.load_study(path)
    message = str(info.value)
    assert str(path) in message and key in message and "\n" not in message
    out = tmp_path / "out"
    assert cli.main(["tune", str(path), "--out", str(out), "--workers", "1"]) == 2
    assert key in capsys.readouterr().err
    assert not out.exists()


def test_shipped_study_loads_and_searches_wide_spaces():
    spec = tune.load_study("default")
    adaptive = {d.name: d for d in spec.space("adaptive")}
    assert adaptive["reference.omega"].low <= 0.1 and adaptive["reference.omega"].high >= 300
    assert adaptive["reference.zeta"].low <= 0.02 and adaptive["reference.zeta"].high >= 2
    assert adaptive["reference.kappa"].low <= 10 and adaptive["reference.kappa"].high >= 1e5
    for d in spec.space("adaptive") + spec.space("clipped-optimal"):
        if d.name.endswith("[*]") or d.name.startswith("lqg."):
            assert d.log and d.high / d.low >= 1e4, d  # four decades at least for every gain scale
    labels = {p: [m[0] for m in spec.motions(p)] for p in ("train", "validation", "test")}
    assert not set(labels["train"]) & (set(labels["validation"]) | set(labels["test"]))
    from cosim.scenarios import ground_motions as gm

    held_out = [m.get("ground_motion", m)["source"] for p in ("validation", "test") for _, m in spec.motions(p)]
    assert set(gm.RECORDS) <= set(held_out)  # every shipped record but El Centro's is held out


@needs_compiler
def test_targets_on_a_windowed_training_motion_penalise_only_adaptive_designs(tmp_path):
    """J2 as the evaluation records it equals the benchmark criterion of cosim.metrics (a second
    implementation) on the same run; a design above max_J2 scores PENALTY plus its relative
    excess (the closed form of the penalty), and only when it is an adaptive design."""
    from cosim.studies import design
    from cosim import metrics

    text = textwrap.dedent(TINY).replace('label = "noise 1"', 'label = "noise 1"\nwindow_s = 2.0')
    text = text.replace("candidates = 2", 'candidates = 2\ntarget_motion = "noise 1"\nmax_J2 = 0.05')
    spec = tune.load_study(write(tmp_path, text))
    (label, motion), = spec.train
    assert motion["simulation"] == {"duration_s": 2.0}  # the window: 2 s of a 1.5 s motion
    ev = design.evaluate(spec.base, "adaptive", {}, spec.train)
    j2 = ev.motions[label]["J2"]
    s = spec.base.replace(ground_motion=motion["ground_motion"], simulation=motion["simulation"])
    result, r = ex.run_scenario(s, {})
    u = ex.run_scenario(s.replace(damper={"enabled": False}), {})[1]
    assert result.time[-1] == pytest.approx(2.0)
    assert j2 == pytest.approx(metrics.benchmark_criteria(r, u)["J2"], rel=1e-12)  # the same samples
    assert j2 > 0.05  # a 2 % floor acceleration is out of reach: the constraint bites
    assert tune.score_of(spec, ev, "adaptive") == pytest.approx(tune.PENALTY + j2 / 0.05 - 1.0, rel=1e-12)
    passive = design.evaluate(spec.base, "passive", {}, spec.train)
    assert tune.score_of(spec, passive, "passive") < tune.PENALTY  # not an adaptive design


# -- a tiny study ------------------------------------------------------------------------------------------
@needs_compiler
def test_tiny_study_resumes_to_the_uninterrupted_result(tmp_path):
    spec = tune.load_study(write(tmp_path))
    whole = tune.run_study(spec, tmp_path / "whole", workers=1)

    seen = []

    def stop(row):
        seen.append(row)
        if len(seen) == 11:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tune.run_study(spec, tmp_path / "cut", workers=1, on_row=stop)
    assert len(rows_of(tmp_path / "cut")) == 11
    with open(tmp_path / "cut" / tune.EVALUATIONS_FILE, "a", encoding="utf-8") as fh:
        fh.write('{"strategy": "adaptive", "phase": "tr')  # a crash in the middle of a line
    resumed = tune.run_study(spec, tmp_path / "cut", workers=1)
    for key in ("wall_time_s", "files"):
        whole.pop(key)
        resumed.pop(key)
    assert resumed == whole
    assert rows_of(tmp_path / "cut") == rows_of(tmp_path / "whole")
    # equal budgets: each seed's training evaluations are exactly population * (budget // population); the
    # file holds each distinct point once (a collapsed population proposes a point again: run once)
    train = [r for r in rows_of(tmp_path / "whole") if r["phase"] == "train" and r["x"] is not None]
    for strategy in spec.strategies:
        assert whole["designs"][strategy] == {"seeds": [3, 4], "evaluations": [16, 16]}
        assert 16 < sum(r["strategy"] == strategy for r in train) <= 16 * 2
    # another spec in the same folder is refused and leaves the file alone
    before = (tmp_path / "cut" / tune.EVALUATIONS_FILE).read_bytes()
    other = tune.load_study(write(tmp_path, textwrap.dedent(TINY).replace("seeds = [3, 4]", "seeds = [3, 5]"), "other"))
    with pytest.raises(tune.StudyError, match="another spec"):
        tune.run_study(other, tmp_path / "cut", workers=1)
    assert (tmp_path / "cut" / tune.EVALUATIONS_FILE).read_bytes() == before


@needs_compiler
def test_cli_tune_writes_parameters_a_scenario_can_load(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["tune", str(write(tmp_path)), "--out", str(out), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "| adaptive | tuned |" in printed
    best = tomllib.loads((out / "best_parameters.toml").read_text(encoding="utf-8"))
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert set(best) == {"passive", "adaptive"}
    for strategy, params in best.items():
        assert params == summary["strategies"][strategy]["chosen"]["parameters"]
    searched = {"reference.zeta"} | {f"identification.Gamma[{i}]" for i in range(1, 6)}
    chosen_default = summary["strategies"]["adaptive"]["chosen"]["is_default"]
    assert set(best["adaptive"]) == (set() if chosen_default else searched)
    # the table is a [controller.parameters] table: a scenario with it reproduces the study's score
    spec = tune.load_study(write(tmp_path))
    label, motion = spec.train[0]
    s = sc.from_dict({"simulation": {"backend": "compiled"}, "controller": {"strategy": "adaptive",
                      "parameters": best["adaptive"]}, "ground_motion": motion})
    result, resp = ex.run_scenario(s, {})
    from cosim.studies import design

    ev = design.evaluate(spec.base, "adaptive", best["adaptive"], spec.train)
    tuned = summary["strategies"]["adaptive"]["tuned"]["train"]
    assert tune.score_of(spec, ev) == tuned["score"]
    peaks = [float(np.max(np.abs(resp.abs_accel_m_per_s2[:, i]))) for i in range(3)]
    ref = design.references(spec.base, spec.train)[label][0]
    assert [p / q for p, q in zip(peaks, ref)] == tuned["motions"][label]["peak"]
    assert (out / "convergence.png").stat().st_size > 10_000
    # the ensemble phase: the sampled plants of the shipped ensemble spec, the same for every design
    from cosim.studies import ensemble

    espec = ensemble.load_spec("default")
    ens = summary["strategies"]["adaptive"]["tuned"]["ensemble"]
    assert len(ens["motions"]) == 3
    first = ensemble.sample_parameters(espec, 0)["scenario_changes"]
    s0 = sc.validate(espec.base.replace(**first).replace(
        controller={"strategy": "adaptive", "parameters": best["adaptive"]}, simulation={"backend": "compiled"}))
    _, r0 = ex.run_scenario(s0, {})
    u0 = ex.run_scenario(s0.replace(damper={"enabled": False}), {})[1]
    peak0 = [float(np.max(np.abs(r0.abs_accel_m_per_s2[:, i])) / np.max(np.abs(u0.abs_accel_m_per_s2[:, i])))
             for i in range(3)]
    assert peak0 == next(iter(ens["motions"].values()))["peak"]


def test_shipped_defaults_are_the_committed_study_designs():
    """The FMU defaults of the adaptive and clipped-optimal strategies are the designs of the
    committed study (docs/data/study/best_parameters.toml, written by `mr-cosim tune default`),
    digit for digit; the passive strategy kept its default (the study's validation chose it)."""
    from fmus.controller import mr_controller_fmu, mr_controller_laws

    path = Path(__file__).resolve().parents[2] / "docs" / "data" / "study" / "best_parameters.toml"
    best = tomllib.loads(path.read_text(encoding="utf-8"))
    assert mr_controller_fmu.fmu_parameters(mr_controller_laws.TUNED_ADAPTIVE) == best["adaptive"]
    assert mr_controller_fmu.fmu_parameters(mr_controller_laws.TUNED_CLIPPED_OPTIMAL) == best["clipped-optimal"]
    assert best["passive"] == {}
    start = {v.name: v.start for v in mr_controller_fmu.variable_table(3)}
    for name, value in {**best["adaptive"], **best["clipped-optimal"]}.items():
        assert start[name] == value, name


@needs_compiler
def test_every_strategy_is_in_the_shipped_study_and_the_new_designs_run_on_a_small_budget(tmp_path):
    """Every controller strategy is a design of the shipped study with its own search space; the
    four classic semi-active laws (fmus/controller/README.md section 7a) run through the study on
    its shipped spaces with a tiny budget: exactly population * (budget // population) training
    evaluations each (the equal-budget rule), every one a finite score (no run failed)."""
    spec = tune.load_study("default")
    assert set(sc.STRATEGIES) <= set(spec.strategies)
    for label in spec.strategies:
        assert spec.space(label)
    shipped = tomllib.loads(Path(tune.shipped_studies()["default"]).read_text("utf-8"))
    new = ["lyapunov", "decentralized-bang-bang", "maximum-energy-dissipation", "modulated-homogeneous-friction"]
    text = textwrap.dedent(TINY).replace('strategies = ["passive", "adaptive"]', f"strategies = {json.dumps(new)}")
    text = text.replace('ensemble = "default"\nensemble_samples = 3\n', "")
    text = text.split("[space.passive]")[0]
    for label in new:
        text += f"\n[space.{label}]\n" + "".join(f'"{k}" = {json.dumps(v)}\n' for k, v in shipped["space"][label].items())
    spec = tune.load_study(write(tmp_path, text))
    summary = tune.run_study(spec, tmp_path / "out", workers=1)
    train = [r for r in rows_of(tmp_path / "out") if r["phase"] == "train" and r["x"] is not None]
    for label in new:
        scores = [r["score"] for r in train if r["strategy"] == label]
        assert summary["designs"][label]["evaluations"] == [16] * len(spec.seeds), label
        assert len(scores) <= 16 * len(spec.seeds) and all(math.isfinite(s) and s < tune.PENALTY for s in scores), label
        assert summary["strategies"][label]["chosen"]["parameters"] is not None


# -- independent motion sets, equal evaluations, the summary's schema ------------------------------------
def test_shipped_study_motion_sets_are_independent_and_the_test_set_is_large():
    """The default spec's sets, read back from the AT2 headers by a second reading (line 2 of each
    file: event, date, station, component) and from the seeds: no station and component, no seed in
    two sets; at least 20 test motions, the five pulse-like records and stochastic earthquakes among
    them; five optimizer seeds; an ensemble that draws no training or validation motion."""
    import importlib.resources

    from cosim.scenarios import ground_motions as gm
    from cosim.scenarios import motion_sets

    spec = tune.load_study("default")
    assert len(spec.seeds) >= 5 and len(spec.test) >= 20

    def station(motion):
        g = motion.get("ground_motion", motion)
        src = g["source"]
        if src in ("band-limited", "kanai-tajimi", "rezaeian-dk"):
            return ("seed", g.get("seed", 1))
        file = "RSN6_IMPVALL.I_I-ELC180-hor1.AT2" if src.startswith("elcentro") else gm.RECORDS[src]["file"]
        line = importlib.resources.files("cosim").joinpath("data", "ground_motions", file).read_text().splitlines()[1]
        parts = [p.strip() for p in line.split(",")]
        return (parts[2], parts[3])

    sets = {p: [station(m) for _, m in spec.motions(p)] for p in ("train", "validation", "test")}
    for p, ids in sets.items():
        assert len(set(ids)) == len(ids), p
    assert not set(sets["train"]) & set(sets["validation"])
    assert not (set(sets["train"]) | set(sets["validation"])) & set(sets["test"])
    assert ("El Centro Array #9", "180") in sets["train"]
    ensemble_ids = {station(m) for _, m in spec.ensemble}
    assert not ensemble_ids & (set(sets["train"]) | set(sets["validation"]))
    test_sources = [m["source"] for _, m in spec.test]
    assert set(motion_sets.PULSE_LIKE) <= set(test_sources)
    assert sum(s == "rezaeian-dk" for s in test_sources) >= 4
    assert not spec.max_J2 and not spec.max_rms_ratio  # the withdrawn El Centro targets


@pytest.mark.parametrize("edit, sets, record", [
    # the PEER El Centro is the training record's station and component
    (lambda t: t.replace('[[validation]]\nlabel = "noise 2"', '[[validation]]\nlabel = "PEER El Centro"\n'
                         '    source = "elcentro-peer"\n\n[[validation]]\nlabel = "noise 2"')
     .replace('label = "noise 1"\nsource = "band-limited"', 'label = "El Centro"\nsource = "elcentro"\n\n'
              '    [[train]]\nlabel = "noise 1"\nsource = "band-limited"'),
     ("[[train]] 'El Centro'", "[[validation]] 'PEER El Centro'"), "record El Centro Array #9 / 180"),
    # a synthetic test motion with a training seed (another source: the same random numbers)
    (lambda t: t.replace('source = "kanai-tajimi"\nduration_s = 1.5\nrms_m_per_s2 = 0.5\nseed = 3',
                         'source = "kanai-tajimi"\nduration_s = 1.5\nrms_m_per_s2 = 0.5\nseed = 1'),
     ("[[train]] 'noise 1'", "[[test]] 'Kanai-Tajimi'"), "seed 1"),
    # the same record twice in one set
    (lambda t: t.replace('[[test]]\nlabel = "Kanai-Tajimi"',
                         '[[test]]\nlabel = "Taft"\nsource = "taft1952"\n\n'
                         '    [[test]]\nlabel = "Taft again"\nsource = "taft1952"\npga_g = 0.2\n\n'
                         '    [[test]]\nlabel = "Kanai-Tajimi"'),
     ("[[test]] 'Taft'", "'Taft again'"), "record Taft Lincoln School / 21"),
])
def test_a_spec_whose_sets_share_a_record_is_refused_in_one_line(tmp_path, edit, sets, record, capsys):
    text = edit(textwrap.dedent(TINY))
    assert text != textwrap.dedent(TINY)
    path = write(tmp_path, text, "shared")
    with pytest.raises(tune.StudyError) as info:
        tune.load_study(path)
    message = str(info.value)
    assert message.startswith(str(path)) and all(s in message for s in sets) and record in message, message
    assert "\n" not in message
    assert cli.main(["tune", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 2
    assert record in capsys.readouterr().err


def test_an_ensemble_that_draws_a_training_motion_is_refused():
    # the shipped default ensemble replays El Centro on half of its samples
    data = tomllib.loads(textwrap.dedent(TINY))
    data["train"] = [{"label": "El Centro", "source": "elcentro"}]
    with pytest.raises(tune.StudyError, match=r"^x\.toml: \[\[train\]\] 'El Centro' and the ensemble 'sample 0 "
                                              r"\(El Centro\)' are the same record El Centro Array #9 / 180"):
        tune.study_from_dict(data, origin="x.toml")


def test_the_optimizer_makes_every_evaluation_on_a_flat_objective():
    """A constant objective collapses the population's scores at once: scipy's convergence test
    with tol = atol = 0 stops it after the first generation (the control below), the study's
    optimizer makes every one of its population * (budget // population) evaluations."""
    from scipy.optimize import differential_evolution

    calls = []

    def flat(points):
        calls.append(len(points))
        return [1.0] * len(points)

    res = tune.optimize([(0.0, 1.0)], flat, budget=80, population=8, seed=1)
    assert res["evaluations"] == sum(calls) == 80
    points = []

    def flat_batch(xs):
        points.append(np.shape(xs)[-1])
        return np.ones(np.shape(xs)[-1])

    control = differential_evolution(flat_batch, [(0.0, 1.0)], maxiter=9, popsize=8, tol=0.0, atol=0.0, polish=False,
                                     updating="deferred", vectorized=True, rng=1)
    assert control.nit == 1 and sum(points) == 16  # stopped early: what the study must not do


def check_summary_schema(summary: dict, spec) -> None:
    """The keys of summary.json that issue readers rely on, recomputed where they can be."""
    from cosim.studies import paired

    per = spec.population * (spec.budget // spec.population)
    assert set(summary["designs"]) == set(spec.strategies)
    for label, d in summary["designs"].items():
        assert d == {"seeds": list(spec.seeds), "evaluations": [per] * len(spec.seeds)}, label
    assert summary["motions"] == {"training": [m[0] for m in spec.train], "validation": [m[0] for m in spec.validation],
                                  "test": [m[0] for m in spec.test], "ensemble": [m[0] for m in spec.ensemble]}
    expected = [(b, phase) for phase, cases in (("test", spec.test), ("ensemble", spec.ensemble)) if len(cases) > 1
                for b in spec.strategies if b != "adaptive"]
    assert [(c["b"], c["motions"]) for c in summary["comparisons"]] == expected
    for c in summary["comparisons"]:
        assert c["a"] == "adaptive"
        labels = summary["motions"][c["motions"]]
        assert c["n"] == len(labels)

        def case(design, label):
            m = summary["strategies"][design]["tuned"][c["motions"]]["motions"][label]
            return (np.mean(m["peak"]) + np.mean(m["rms"])) / 2.0  # the objective peak+rms

        d = np.array([case("adaptive", k) - case(c["b"], k) for k in labels])
        np.testing.assert_allclose(c["differences"], d, rtol=0, atol=1e-15)
        assert c["mean_difference"] == pytest.approx(d.mean(), abs=1e-15)
        assert c["wins_a"] == int(np.sum(d < 0))
        lo, hi = c["ci95"]
        assert lo <= c["mean_difference"] <= hi
        assert 0.0 < c["p_value"] <= 1.0
        assert c["significant"] == ((lo > 0 or hi < 0) and c["p_value"] < paired.ALPHA)


@needs_compiler
def test_the_summary_carries_seeds_evaluations_motions_and_comparisons(tmp_path):
    spec = tune.load_study(write(tmp_path))
    summary = tune.run_study(spec, tmp_path / "out", workers=1)
    check_summary_schema(json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8")), spec)
    assert [c["motions"] for c in summary["comparisons"]] == ["ensemble"]  # one test motion: no interval
    assert (tmp_path / "out" / "force.png").stat().st_size > 10_000


# -- the shipped quick spec --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("quick")
    spec = tune.load_study("quick")
    one = tune.run_study(spec, root / "one", workers=1)
    two = tune.run_study(spec, root / "two", workers=2)
    return spec, root, one, two


@pytest.mark.slow
@needs_compiler
def test_quick_study_on_dask_equals_the_one_worker_run_and_has_the_schema(quick_runs):
    spec, root, one, two = quick_runs
    for s in (one, two):
        s.pop("wall_time_s")
        s.pop("files")
    assert two == one
    check_summary_schema(json.loads((root / "one" / "summary.json").read_text(encoding="utf-8")), spec)
    assert (root / "one" / "summary.md").read_text(encoding="utf-8") == (root / "two" / "summary.md").read_text(
        encoding="utf-8")


@pytest.mark.slow
@needs_compiler
def test_a_perturbed_study_summary_cell_makes_docs_check_fail(quick_runs, tmp_path):
    """The study table of docs/study.md is generated from docs/data/study/summary.md: with the quick
    study's summary in a copy of the docs, `mr-cosim docs` writes the table, `--check` then passes,
    and one changed digit in the summary makes it fail, naming docs/study.md."""
    import shutil

    from cosim.builds import docs

    _, root, _, _ = quick_runs
    repo = Path(__file__).resolve().parents[2]
    shutil.copytree(repo / "docs", tmp_path / "docs")
    for rel in docs.FMU_READMES.values():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(repo / rel, tmp_path / rel)
    summary = tmp_path / "docs" / "data" / "study" / "summary.md"
    shutil.copy(root / "one" / "summary.md", summary)
    assert docs.write_all(root=tmp_path) == [tmp_path / "docs" / "study.md"]  # the quick study's table written
    assert docs.write_all(check=True, root=tmp_path) == []
    text = summary.read_text(encoding="utf-8")
    row = next(line for line in text.splitlines() if line.startswith("| adaptive | tuned |"))
    cell = row.split(" | ")[2]  # the training objective, 4 decimals
    bumped = f"{float(cell) + 1e-4:.4f}"
    summary.write_text(text.replace(row, row.replace(f"| {cell} |", f"| {bumped} |", 1)), encoding="utf-8")
    assert docs.write_all(check=True, root=tmp_path) == [tmp_path / "docs" / "study.md"]


@pytest.mark.slow
@needs_compiler
def test_the_chosen_parameters_reproduce_the_test_scores(quick_runs):
    """best_parameters.toml evaluated afresh on the spec's test motions gives the summary's test
    scores to 1e-12 (the same runs: only the summing order could differ). At the final study the
    same check runs on docs/data/study/."""
    from cosim.studies import design

    spec, root, one, _ = quick_runs
    best = tomllib.loads((root / "one" / "best_parameters.toml").read_text(encoding="utf-8"))
    summary = json.loads((root / "one" / "summary.json").read_text(encoding="utf-8"))
    for label in spec.strategies:
        ev = design.evaluate(spec.base, spec.strategy_of(label), best[label], spec.test)
        tuned = summary["strategies"][label]["tuned"]["test"]
        assert tune.objective_of(spec, ev.motions) == pytest.approx(tuned["objective"], rel=1e-12, abs=0), label
        for motion, m in ev.motions.items():
            assert m["peak"] == pytest.approx(tuned["motions"][motion]["peak"], rel=1e-12), (label, motion)
