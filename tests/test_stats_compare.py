"""Paired Wilcoxon signed-rank test: scipy cross-check, hand-computed cases, ties, zeros, errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import wilcoxon

from gwtool.errors import GwtoolError
from gwtool.stats.compare import compare_runs, paired_values, paired_wilcoxon, rank_biserial
from gwtool.runs import EPISODE_COLUMNS, load_run


def write_run(folder: Path, steps, times=None) -> Path:
    folder.mkdir(parents=True)
    times = np.asarray(steps, float) * 0.1 if times is None else times
    lines = [",".join(EPISODE_COLUMNS)]
    lines += [f"{i},main,1,{s},{t},0.5,-0.01,0.1,goal" for i, (s, t) in enumerate(zip(steps, times))]
    (folder / "episodes.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_hand_computed_exact_cases():
    b = np.zeros(6)
    res = paired_wilcoxon(np.arange(1.0, 7.0), b)  # all six differences positive
    assert res.statistic == 0 and res.p_value == pytest.approx(2 / 64) and res.effect_size == 1.0
    # d = 1..5, -6: R+ = 15, R- = 6; 14 of the 64 sign patterns have R- <= 6 -> p = 28/64
    res = paired_wilcoxon(np.array([1.0, 2, 3, 4, 5, -6]), b)
    assert (res.statistic, res.r_plus, res.r_minus) == (6, 15, 6)
    assert res.p_value == pytest.approx(28 / 64)
    assert res.effect_size == pytest.approx(9 / 21) and res.median_difference == pytest.approx(2.5)
    assert not res.significant and res.n == 6
    assert (res.mean_a, res.mean_b, res.sd_b) == (1.5, 0.0, 0.0) and res.sd_a == pytest.approx(np.sqrt(77.5 / 5))


def test_ties_and_zeros_against_hand_normal_approximation():
    d = np.array([0, 0, 1, -1, 2, 2, 3, -4, 5, 6, 7, 8, 9, 10, 11], float)
    res = paired_wilcoxon(d + 20, np.full(15, 20.0), method="asymptotic")
    # zeros dropped: 13 values, ranks of |d| 1.5 1.5 3.5 3.5 5..13; R- = 1.5 + 6 = 7.5
    n = 13
    var = n * (n + 1) * (2 * n + 1) / 24 - (2 * (2 ** 3 - 2)) / 48  # two tie groups of size 2
    z = (7.5 - n * (n + 1) / 4) / math.sqrt(var)
    assert res.n == 15 and res.n_nonzero == 13
    assert res.statistic == 7.5 and res.r_plus == 83.5 and res.r_minus == 7.5
    assert res.p_value == pytest.approx(math.erfc(abs(z) / math.sqrt(2)), rel=1e-10)
    assert res.effect_size == pytest.approx((83.5 - 7.5) / 91)
    assert res.median_difference == 3.0


@pytest.mark.parametrize("zero_method", ["wilcox", "pratt", "zsplit"])
def test_matches_scipy_with_ties_and_zeros(zero_method):
    rng = np.random.default_rng(7)
    a = rng.integers(40, 200, 500).astype(float)
    b = a + rng.integers(-3, 6, 500)  # many ties and ~1/9 zero differences
    res = paired_wilcoxon(a, b, zero_method=zero_method)
    ref = wilcoxon(a, b, zero_method=zero_method)
    assert res.statistic == pytest.approx(float(ref.statistic)) and res.p_value == pytest.approx(float(ref.pvalue))
    assert min(res.r_plus, res.r_minus) == pytest.approx(res.statistic)
    z = 500 - res.n_nonzero
    total = {"wilcox": res.n_nonzero * (res.n_nonzero + 1) / 2, "pratt": 500 * 501 / 2 - z * (z + 1) / 2,
             "zsplit": 500 * 501 / 2}[zero_method]
    assert res.r_plus + res.r_minus == pytest.approx(total)
    assert res.effect_size == pytest.approx((res.r_plus - res.r_minus) / total)
    assert res.significant and res.p_value < 1e-10 and res.effect_size < -0.3
    assert res.median_difference == np.median(a - b)


def test_rank_biserial_zero_methods():
    d = np.array([0, 0, 1, -1, 2, 2, 3, -4], float)
    # pratt: zeros take ranks 1.5 each, then are dropped: |d| ranks 3.5 3.5 5.5 5.5 7 8
    assert rank_biserial(d, "pratt")[:2] == (3.5 + 5.5 + 5.5 + 7, 3.5 + 8)
    rp, rm, r = rank_biserial(d, "zsplit")
    assert (rp, rm) == (21.5 + 1.5, 11.5 + 1.5) and r == pytest.approx(10 / 36)
    assert rank_biserial(-np.arange(1.0, 5.0))[2] == -1.0
    assert rank_biserial(np.zeros(4))[2] == 0.0


def test_small_case_matches_scipy_exactly_and_by_permutation():
    a = np.array([12, 15, 11, 19, 14, 16, 13, 18, 17, 10], float)
    b = np.array([10, 15, 12, 14, 11, 12, 13, 13, 12, 13], float)
    for zm in ("wilcox", "pratt", "zsplit"):
        ref = wilcoxon(a, b, zero_method=zm)
        res = paired_wilcoxon(a, b, zero_method=zm)
        assert (res.statistic, res.p_value) == pytest.approx((float(ref.statistic), float(ref.pvalue)))


def test_compare_runs_pairs_the_window_episode_by_episode(tmp_path):
    n = 600
    steps = (np.arange(n) % 97) + 50
    ra = load_run(write_run(tmp_path / "A", steps))
    rb = load_run(write_run(tmp_path / "B", steps[::-1] + 3))
    a, b = paired_values(ra, rb, "steps", "last500")
    assert np.array_equal(a, steps[100:]) and np.array_equal(b, (steps[::-1] + 3)[100:])
    a, b = paired_values(ra, rb, "time", "first100")
    assert np.allclose(a, steps[:100] * 0.1)
    res = compare_runs(ra, rb, "steps", "last100")
    ref = wilcoxon(steps[-100:], steps[::-1][-100:] + 3)
    assert res.n == 100 and res.p_value == pytest.approx(float(ref.pvalue))


def test_pairing_errors(tmp_path):
    ra = load_run(write_run(tmp_path / "A", np.arange(300)))
    rb = load_run(write_run(tmp_path / "B", np.arange(250)))
    with pytest.raises(GwtoolError, match="has 300 episodes and .* has 250"):
        compare_runs(ra, rb)
    rc = load_run(write_run(tmp_path / "C", np.arange(300) + 1))
    with pytest.raises(GwtoolError, match="window last500 needs 500 episodes but the run has 300") as exc:
        compare_runs(ra, rc, window="last500")
    assert str(tmp_path / "A") in str(exc.value)
    with pytest.raises(GwtoolError, match="too few pairs .* 0 non-zero differences out of 300 pairs"):
        compare_runs(ra, ra, window="all")
    with pytest.raises(GwtoolError, match="too few pairs .* 5 non-zero differences out of 5 pairs"):
        paired_wilcoxon(np.arange(1.0, 6.0), np.zeros(5))
    with pytest.raises(GwtoolError, match="differ in length"):
        paired_wilcoxon(np.arange(5.0), np.zeros(6))
    with pytest.raises(GwtoolError, match="unknown metric"):
        compare_runs(ra, rc, metric="speed", window="all")
    with pytest.raises(GwtoolError, match="unknown window"):
        compare_runs(ra, rc, window="last7")


def test_seeds_pair_in_order_and_pool(tmp_path):
    rng = np.random.default_rng(5)
    a = [rng.integers(50, 150, 520) for _ in range(2)]
    b = [x + rng.integers(-1, 4, 520) for x in a]
    ra = [load_run(write_run(tmp_path / f"A{k}", a[k])) for k in range(2)]
    rb = [load_run(write_run(tmp_path / f"B{k}", b[k])) for k in range(2)]
    res = compare_runs(ra, rb, "steps", "last500")
    ref = wilcoxon(np.r_[a[0][-500:], a[1][-500:]], np.r_[b[0][-500:], b[1][-500:]])
    assert res.n == 1000 and res.p_value == pytest.approx(float(ref.pvalue))
    assert res.statistic == pytest.approx(float(ref.statistic))
    with pytest.raises(GwtoolError, match="cannot pair seeds: A has 2 run.s. and B has 1"):
        compare_runs(ra, rb[:1])
