"""Paired statistics (cosim/studies/paired.py) against values worked out by hand.

References: the exact Wilcoxon signed-rank distribution counted by hand (2^n equally likely sign
patterns), the exact bootstrap distribution of a two-point sample, and the normal approximation
of the mean's interval for a large sample.
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.studies import paired


def test_differences_mean_and_wins_are_those_of_the_cases():
    out = paired.paired([0.30, 0.25, 0.40, 0.35], [0.32, 0.25, 0.38, 0.36])
    np.testing.assert_allclose(out["differences"], [-0.02, 0.0, 0.02, -0.01], atol=1e-15)
    assert out["mean_difference"] == pytest.approx(-0.0025, abs=1e-15)
    assert (out["n"], out["wins_a"], out["ties"]) == (4, 2, 1)


def test_wilcoxon_p_value_is_the_exact_count_of_sign_patterns():
    # n = 5, no ties: the 32 sign patterns of ranks 1..5 are equally likely under the null.
    # d = -1..-5: W+ = 0, only the all-negative (and, two-sided, the all-positive) pattern is as
    # extreme: p = 2/32
    assert paired.paired([0, 0, 0, 0, 0], [1, 2, 3, 4, 5])["p_value"] == pytest.approx(2 / 32, rel=1e-12)
    # d = [1, -2, -3, -4, -5]: W+ = 1; patterns with W+ <= 1: {} and {1}: p = 2 * 2/32
    assert paired.paired([1, 0, 0, 0, 0], [0, 2, 3, 4, 5])["p_value"] == pytest.approx(4 / 32, rel=1e-12)
    # d = [2, -1, -3, -4, -5]: W+ = 2; patterns with W+ <= 2: {}, {1}, {2}: p = 2 * 3/32
    assert paired.paired([2, 0, 0, 0, 0], [0, 1, 3, 4, 5])["p_value"] == pytest.approx(6 / 32, rel=1e-12)


def test_bootstrap_interval_of_a_two_point_sample_is_its_range():
    # d = [0, 1]: a resample's mean is 0, 0.5 or 1 with probabilities 1/4, 1/2, 1/4, so the 2.5 %
    # and 97.5 % points of the bootstrap distribution are 0 and 1 (a 2.5 % tail holds only
    # resamples of one value; the chance that fewer than 2.5 % of 9999 resamples are all-0 is
    # below 1e-100)
    out = paired.paired([0.0, 1.0], [0.0, 0.0], seed=5)
    assert out["ci95"] == [0.0, 1.0]
    assert not out["significant"]


def test_bootstrap_interval_of_a_large_sample_is_the_normal_one():
    # n = 400 normal differences: the mean's 95 % interval is mean +- 1.96 s / sqrt(n) to within the
    # bootstrap's Monte Carlo error and the O(1/n) difference between the two (5 % of the half-width)
    rng = np.random.default_rng(11)
    d = rng.normal(-0.01, 0.02, 400)
    out = paired.paired(d, np.zeros_like(d), seed=3)
    half = 1.96 * np.std(d, ddof=1) / np.sqrt(d.size)
    np.testing.assert_allclose(out["ci95"], [d.mean() - half, d.mean() + half], atol=0.05 * half)
    assert out["significant"] and out["p_value"] < 1e-6  # the mean is 10 standard errors below 0
    again = paired.paired(d, np.zeros_like(d), seed=3)
    assert again == out  # seeded


def test_four_wins_of_four_are_not_significant():
    # every difference negative: the bootstrap interval excludes 0, but the exact signed-rank p of
    # n = 4 cannot be below 2/16 = 0.125: no significant difference is claimed
    out = paired.paired([0.1, 0.2, 0.3, 0.4], [0.2, 0.4, 0.6, 0.8])
    assert out["ci95"][1] < 0 and out["p_value"] == pytest.approx(2 / 16, rel=1e-12) and not out["significant"]


def test_no_difference_is_no_evidence():
    out = paired.paired([0.3, 0.4, 0.5], [0.3, 0.4, 0.5])
    assert out["ci95"] == [0.0, 0.0] and out["p_value"] == 1.0 and out["ties"] == 3 and not out["significant"]


@pytest.mark.parametrize("a, b, word", [([1.0, 2.0], [1.0], "shapes"), ([1.0], [2.0], "at least 2"),
                                        ([1.0, np.inf], [1.0, 2.0], "non-finite")])
def test_bad_input_is_a_one_line_error(a, b, word):
    with pytest.raises(ValueError, match=word) as info:
        paired.paired(a, b)
    assert "\n" not in str(info.value)
