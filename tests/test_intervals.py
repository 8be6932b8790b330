"""The two-group statistics every page shares (srl.analysis.stats): the exact bootstrap against brute force,
Welch against SciPy, the permutation p against a hand count, TOST, and the last-three protocol."""

import itertools
import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from srl.analysis.runs import find_runs
from srl.analysis.stats import (bootstrap_interval, compare, compare_paired, equivalent, paired_t_interval,
                                permutation_p, protocol_value, score_matrices, sign_flip_p, welch_interval)
from srl.analysis.table import build
from srl.errors import UserError
from test_results import write_run


def brute_force_difference(a, b):
    """mean(a*) - mean(b*) over every one of the n^n * m^m resamples, each once."""
    return np.array([np.mean(ra) - np.mean(rb) for ra in itertools.product(a, repeat=len(a))
                     for rb in itertools.product(b, repeat=len(b))])


def test_the_exact_bootstrap_is_the_enumeration_of_every_resample():
    a, b = [165.0, 436.0, 920.0], [743.0, 946.0, 503.0]
    low, high, how = bootstrap_interval(a, b)
    every = brute_force_difference(a, b)
    assert len(every) == 729 and how == "exact bootstrap (729 equally likely resamples)"
    assert (low, high) == tuple(np.quantile(every, [0.025, 0.975], method="inverted_cdf"))
    # one group: the 27 resample means of 3 seeds
    one = [np.mean(r) for r in itertools.product(a, repeat=3)]
    assert bootstrap_interval(a)[:2] == tuple(np.quantile(one, [0.025, 0.975], method="inverted_cdf"))
    # 4 against 3: 256 * 27 resamples, 35 * 10 distinct pairs
    c = [1.0, 2.0, 4.0, 8.0]
    assert bootstrap_interval(c, a)[:2] == tuple(np.quantile(brute_force_difference(c, a), [0.025, 0.975],
                                                             method="inverted_cdf"))


def test_a_bootstrap_past_the_exact_limit_is_seeded_and_says_so():
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 1, 12), rng.normal(1, 1, 12)  # 1,352,078^2 distinct resample pairs
    first, again = bootstrap_interval(a, b, reps=4000, seed=7), bootstrap_interval(a, b, reps=4000, seed=7)
    assert first == again and first[2] == "bootstrap (4,000 resamples, seed 7)"
    assert first[0] < a.mean() - b.mean() < first[1]


def test_welch_is_scipys_interval():
    a, b = [805.0, 812.0, 790.0, 799.0, 830.0], [743.0, 174.0, 418.0]
    expected = scipy_stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert welch_interval(a, b) == pytest.approx((expected.low, expected.high))
    assert welch_interval([200.0, 200.0], [200.0, 200.0]) == (0.0, 0.0)  # no spread: a point


def test_the_permutation_p_is_a_hand_count():
    # 3 against 3: C(6, 3) = 20 splits. Observed |mean diff| = |2 - 5| = 3; the splits at least that far apart
    # are the observed one and its mirror ({1,2,3} and {4,5,6} as group a): p = 2 / 20.
    p, how = permutation_p([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    assert (p, how) == (pytest.approx(0.1), "exact permutation (20 splits)")
    # [1, 2, 4] against [3, 5, 6]: a split whose group a sums to S differs by |2S - 21| / 3, observed 7 / 3, so
    # S <= 7 or S >= 14: {1,2,3} (6), {1,2,4} (7), {3,5,6} (14), {4,5,6} (15); 4 splits of 20.
    assert permutation_p([1.0, 2.0, 4.0], [3.0, 5.0, 6.0])[0] == pytest.approx(4 / 20)
    assert permutation_p([5.0, 5.0, 5.0], [5.0, 5.0, 5.0])[0] == 1.0  # every split ties with the observed one
    big = permutation_p(list(range(12)), list(range(100, 112)), reps=500, seed=1)  # C(24, 12) > the limit
    assert big == (pytest.approx(1 / 501), "permutation (500 random splits, seed 1)")


def test_three_seeds_a_side_are_never_separated_and_the_verdict_says_why():
    c = compare([900.0, 910.0, 905.0], [100.0, 110.0, 105.0])
    assert c.welch[0] > 0 and c.p == pytest.approx(0.1) and not c.separated
    assert c.verdict() == "not separated (p cannot go below 0.1 at these seeds)"
    five = compare([900.0, 910.0, 905.0, 902.0, 897.0], [100.0, 110.0, 105.0, 98.0, 101.0])
    assert five.separated and five.p == pytest.approx(2 / math.comb(10, 5)) and five.verdict() == "separated"
    # 3 against 2: no split mirrors the observed one, so the floor is 1 / C(5, 2), and the verdict says 0.1
    uneven = compare([900.0, 910.0, 905.0], [100.0, 110.0])
    assert uneven.p == pytest.approx(1 / 10)
    assert uneven.verdict() == "not separated (p cannot go below 0.1 at these seeds)"
    with pytest.raises(UserError, match="at least 2 seeds a side"):
        compare([1.0], [2.0, 3.0])


def test_the_paired_comparison_is_on_the_per_seed_differences():
    a, b = [0.40, 0.52, 0.31, 0.45, 0.38], [0.10, 0.30, 0.05, 0.20, 0.21]
    expected = scipy_stats.ttest_rel(a, b).confidence_interval(0.95)
    assert paired_t_interval(np.subtract(a, b)) == pytest.approx((expected.low, expected.high))
    # sign flips by hand: d = [3, 1, 1] has |mean| 5/3, and of the 8 sums +-3 +-1 +-1 only 5 and -5 reach 5
    assert sign_flip_p([3.0, 1.0, 1.0]) == (pytest.approx(2 / 8), "exact sign flip (8 patterns)")
    # d = [3, 1, -1]: |mean| 1, and the sums 5, 3, 3, -3, -3, -5 reach 3; 1 and -1 do not: 6 of 8
    assert sign_flip_p([3.0, 1.0, -1.0])[0] == pytest.approx(6 / 8)
    assert sign_flip_p(np.arange(1.0, 25.0), reps=300, seed=2) == (pytest.approx(1 / 301),
                                                                  "sign flip (300 random patterns, seed 2)")
    c = compare_paired(a, b)
    d = np.subtract(a, b)
    assert c.paired and c.difference == pytest.approx(d.mean())
    assert c.bootstrap == bootstrap_interval(d)[:2] and c.welch == paired_t_interval(d)
    # every pair the same way round: the paired t interval excludes 0, but 5 pairs cannot go below 2/32
    assert c.welch[0] > 0 and c.p == pytest.approx(2 / 32) and not c.separated
    assert c.verdict() == "not separated (p cannot go below 0.062 at these seeds)"
    assert "paired t [" in c.text(3)
    six = compare_paired([*a, 0.50], [*b, 0.22])
    assert six.separated and six.p == pytest.approx(2 / 64) and six.verdict() == "separated"
    # a shared offset per seed (the seed's initial weights) is what pairing takes out: unpaired, the same
    # runs are not told apart
    offset = np.array([0.0, 0.5, -0.4, 0.3, -0.2])
    shifted_a, shifted_b = np.add(a, offset), np.add(b, offset)
    assert compare_paired(shifted_a, shifted_b).welch == pytest.approx(c.welch)
    assert compare(shifted_a, shifted_b).welch[0] < 0 < compare(shifted_a, shifted_b).welch[1]
    with pytest.raises(UserError, match="matches seed with seed"):
        compare_paired([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(UserError, match="at least 2 matched seeds"):
        compare_paired([1.0], [2.0])


def test_equivalence_is_two_one_sided_welch_tests():
    a, b = [800.0, 810.0, 790.0, 805.0, 795.0], [802.0, 798.0, 808.0, 792.0, 800.0]
    ok, p = equivalent(a, b, margin=30.0)
    diff, se = np.mean(a) - np.mean(b), math.sqrt(np.var(a, ddof=1) / 5 + np.var(b, ddof=1) / 5)
    df = scipy_stats.ttest_ind(a, b, equal_var=False).df
    hand = max(scipy_stats.t.sf((diff + 30) / se, df), scipy_stats.t.cdf((diff - 30) / se, df))
    assert ok and p == pytest.approx(hand)
    low, high = scipy_stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.90)
    assert -30 < low and high < 30  # the same verdict as the 90% interval inside the margin
    assert not equivalent(a, b, margin=2.0)[0]  # a margin inside the noise: not shown
    assert not equivalent([0.0, 900.0, 0.0], [800.0, 810.0, 790.0], margin=100.0)[0]  # not separated is not equal
    with pytest.raises(UserError, match="must be positive"):
        equivalent(a, b, margin=0.0)


def test_the_last_three_protocol_is_the_mean_of_the_last_three_evaluations(tmp_path):
    assert protocol_value([0.0, 503.0, 165.0, 400.0], "last3") == pytest.approx((503 + 165 + 400) / 3)
    assert protocol_value([10.0, 30.0], "last3") == 20.0  # fewer than three: all there are
    curve = [(0, 0.0), (10000, 600.0), (20000, 800.0), (30000, 200.0), (40000, 500.0)]
    write_run(tmp_path, "e", "dmc/cup_catch", "srl", 1, curve)
    write_run(tmp_path, "e", "dmc/cup_catch", "srl", 2, [(0, 0.0), (40000, 900.0)])
    cell = build(find_runs(tmp_path / "e"), "reward", "last3")[2]["srl", "dmc/cup_catch"]
    assert cell.values == (pytest.approx(500.0), pytest.approx(450.0))  # (800 + 200 + 500) / 3; (0 + 900) / 2
    matrices = score_matrices(find_runs(tmp_path / "e"), "last3")[0]
    assert matrices["srl"][:, 0] == pytest.approx([0.5, 0.45])
    with pytest.raises(UserError, match="is not one of"):
        protocol_value([1.0], "median")


@pytest.mark.slow
def test_stats_against_prints_each_difference_with_its_three_figures(tmp_path, capsys):
    from srl.cli import main

    for seed, (ours, theirs) in enumerate(((900.0, 100.0), (500.0, 300.0), (700.0, 200.0)), start=1):
        write_run(tmp_path, "e", "dmc/walker_walk", "srl", seed, [(0, 0.0), (1000, ours)])
        write_run(tmp_path, "e", "dmc/walker_walk", "drqv2", seed, [(0, 0.0), (1000, theirs)])
    assert main(["stats", str(tmp_path / "e"), "--reps", "200", "--against", "drqv2"]) == 0
    out = capsys.readouterr().out
    c = compare([900.0, 500.0, 700.0], [100.0, 300.0, 200.0])
    row = (f"| srl | dmc/walker_walk | 3 / 3 | +500 | [{c.bootstrap[0]:.0f}, {c.bootstrap[1]:.0f}] | "
           f"[{c.welch[0]:.0f}, {c.welch[1]:.0f}] | 0.1 | not separated (p cannot go below 0.1 at these seeds) |")
    assert row in out and "exact bootstrap (729 equally likely resamples)" in out
    assert main(["stats", str(tmp_path / "e"), "--reps", "200", "--against", "dbc"]) == 2
    assert "no such method here; the methods are drqv2, srl" in capsys.readouterr().err
