"""The figures the results page (docs/results.md, the verdict) quotes, recomputed: the compare
table's rows it cites, the issue's targets on El Centro, and the study page's table against the
committed study summary.

References: the pages' own numbers (each written there by `mr-cosim docs` from the summary.md
that `mr-cosim compare` or `mr-cosim tune default` wrote as they ran). Margins: 0.5 % of a value for a rerun on another libm
(the runs are deterministic; the adaptive loop is no longer round-off sensitive with the tuned
defaults, tests/master/test_ssp.py), nothing wider.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from cosim.studies import experiments
from cosim import metrics, native
from cosim.master.backends import compiled
from cosim.scenarios import scenario as sc

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(native.c_compiler() is None and not compiled.available(),
                                reason="no C compiler (CC, cc or gcc on PATH): the figures are recomputed on the compiled backend")


def run(motion, **changes):
    s = sc.Scenario().replace(simulation={"backend": "compiled"})
    if motion == "random":
        s = s.replace(ground_motion=experiments.RANDOM_MOTION)
    s = experiments.case_scenario(s, changes)
    return experiments.run_scenario(s, {})[1]


def readme_row(motion: str, label: str) -> list:
    """The compare table's row of the results page, as numbers."""
    text = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    line = next(ln for ln in text.splitlines() if ln.startswith(f"| {motion} | {label} |"))
    return [float(c) if re.fullmatch(r"-?[0-9.]+", c.strip()) else None for c in line.strip("|").split("|")[2:]]


@pytest.mark.parametrize("motion", ["El Centro", "random"])
@pytest.mark.parametrize("key, label", [("adaptive", "adaptive"), ("clipped-optimal", "clipped-optimal"),
                                        ("passive-1V", "passive-on 1.0 V")])
def test_compare_rows_of_the_results_page(motion, key, label):
    changes = dict(next(c for k, _, c in experiments.COMPARE_CASES if k == key))
    s = metrics.summary(run("El Centro" if motion == "El Centro" else "random", **changes))
    row = readme_row(motion, label)
    got = s["peak_abs_accel_m_per_s2"] + s["rms_abs_accel_m_per_s2"]
    np.testing.assert_allclose(got, row[:6], rtol=5e-3, atol=1e-3)  # printed to 3 decimals


def test_the_study_figures_on_el_centro_8s_reproduce_on_their_building():
    """docs/results.md quotes the shipped default's mean-over-floors RMS ratio 0.1533 and J2
    0.2945 on El Centro x5 over an 8 s window, from the committed design study, which ran on the
    shear-frame fit of the Dyke et al. (1996) frame (the default building before issue 23): a
    fresh run on that building gives them at the printed digits. (The El Centro targets these
    numbers were once compared with are withdrawn, issue 21; the study is rerun on the published
    matrices there.)"""
    from fmus.structure import shear_frame_models as sfm

    frame = sfm.dyke1996_params()
    base = sc.Scenario().replace(simulation={"backend": "compiled", "duration_s": 8.0},
                                 structure={"masses_kg": frame.masses_kg, "stiffnesses_N_per_m": frame.stiffnesses_N_per_m,
                                            "damping_N_s_per_m": frame.damping_N_s_per_m})
    u = experiments.run_scenario(base.replace(damper={"enabled": False}), {})[1]
    r = experiments.run_scenario(base, {})[1]
    su, s = metrics.summary(u), metrics.summary(r)
    rms = float(np.mean(np.array(s["rms_abs_accel_m_per_s2"]) / np.array(su["rms_abs_accel_m_per_s2"])))
    j2 = metrics.benchmark_criteria(r, u)["J2"]
    assert abs(rms - 0.1533) <= 5e-5 and abs(j2 - 0.2945) <= 5e-5  # printed to 4 decimals: half a unit of the last


def test_study_table_of_the_study_page_is_the_committed_summary():
    """The study page's table is docs/data/study/summary.md's, and its cited scores are there."""
    readme = (ROOT / "docs" / "study.md").read_text(encoding="utf-8")
    summary_md = (ROOT / "docs" / "data" / "study" / "summary.md").read_text(encoding="utf-8")
    table = summary_md.split("\n\n")[1]
    assert table in readme
    summary = json.loads((ROOT / "docs" / "data" / "study" / "summary.json").read_text(encoding="utf-8"))
    e = summary["strategies"]
    results = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    # the scores docs/results.md cites, each as the committed summary has it at the printed digits
    for design, phase, cited in [("adaptive", "train", "0.2596"), ("adaptive", "validation", "0.3115"),
                                 ("adaptive", "test", "0.3560"), ("clipped-optimal", "train", "0.2505"),
                                 ("clipped-optimal", "validation", "0.2995"), ("clipped-optimal", "test", "0.3587"),
                                 ("adaptive-frozen-fit", "test", "0.3573"), ("adaptive-frozen-prior", "test", "0.3397")]:
        assert f"{e[design]['tuned'][phase]['objective']:.4f}" == cited, (design, phase)
        assert cited in results, cited
    for design, cited in [("adaptive", "0.289"), ("clipped-optimal", "0.314"), ("adaptive-frozen-fit", "0.304")]:
        assert f"{e[design]['tuned']['ensemble']['percentiles_5_50_95'][1]:.3f}" == cited, design
        assert f"median {cited}" in results or f"{cited} against" in results or f"against {cited}" in results
    # the constraints: the chosen adaptive design meets them, the frozen-prior one cannot
    el = e["adaptive"]["tuned"]["train"]["motions"]["El Centro"]
    assert el["J2"] <= 0.295 and sum(el["rms"]) / len(el["rms"]) <= 0.1545
    assert e["adaptive"]["tuned"]["train"]["constraints_met"]
    assert not e["adaptive-frozen-prior"]["tuned"]["train"]["constraints_met"]
    assert e["passive"]["chosen"]["is_default"]


def test_the_readme_headline_quotes_the_committed_results():
    """The README's "What it found" paragraph: each number it states, against the file it comes
    from (the committed study summary, the committed compare summary), at the printed digits."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    found = readme.split("## What it found", 1)[1].split("\n## ", 1)[0]
    found = " ".join(found.split())
    e = json.loads((ROOT / "docs" / "data" / "study" / "summary.json").read_text(encoding="utf-8"))["strategies"]
    test = {d: e[d]["tuned"]["test"]["objective"] for d in ("adaptive", "clipped-optimal")}
    assert f"({test['adaptive']:.3f} against {test['clipped-optimal']:.3f})" in found
    median = {d: e[d]["tuned"]["ensemble"]["percentiles_5_50_95"][1] for d in ("adaptive", "clipped-optimal")}
    assert f"(median {median['adaptive']:.3f} against {median['clipped-optimal']:.3f})" in found
    j2 = {label: readme_row("El Centro", label)[9] for label in ("adaptive", "adaptive, gains 0")}  # the J2 column
    assert f"El Centro J2 {j2['adaptive']:.3f} against {j2['adaptive, gains 0']:.3f} with the gains at 0" in found
    el = e["adaptive"]["tuned"]["train"]["motions"]["El Centro"]  # the 8 s window
    assert f"(J2 {el['J2']:.4f}, RMS ratio {sum(el['rms']) / len(el['rms']):.4f})" in found
    adaptive, one_volt = readme_row("El Centro", "adaptive"), readme_row("El Centro", "passive-on 1.0 V")
    assert f"floor-1 RMS is {round(100 * (adaptive[3] / one_volt[3] - 1))} % higher" in found
