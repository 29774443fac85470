"""Paired statistics of the held-out evaluation, on hand-checkable tables."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from ugvplan.errors import InputError
from ugvplan.evaluation.statistics import (
    FAILURE_COUNTED,
    IN_VIEW_SHARE,
    across_missions,
    compare,
    failure_counted_time,
    mcnemar,
    paired,
    paired_bootstrap,
    stratified_wet,
    with_derived_columns,
)

# Student t quantiles t_0.975(df) from a printed table (not from scipy).
T975 = {2: 4.302652729911275, 3: 3.182446305284263}


def table(oracle: list[float], **strategies: list[float]) -> pd.DataFrame:
    """A runs table: ``oracle`` is the oracle's time per realization (NaN: no route); each
    strategy's list its time per realization (NaN: failed). Exposure is a third of the
    time."""
    rows = []
    for name, times in {"oracle": oracle, **strategies}.items():
        for r, (t, o) in enumerate(zip(times, oracle, strict=True)):
            rows.append(
                {
                    "realization": r,
                    "strategy": name,
                    "arrived": not math.isnan(t),
                    "time_s": t,
                    "exposure_s": t / 3,
                    "oracle_time_s": o,
                    "replans": 0,
                }
            )
    return pd.DataFrame(rows)


NAN = float("nan")


# --------------------------------------------------------------------------- per row


def test_failure_counted_time_counts_failures_at_the_cap_and_drops_no_route() -> None:
    # r0: arrived in 100 s; r1: failed while the oracle took 90 s; r2: no route at all.
    runs = table([80.0, 90.0, NAN], fastest_C=[100.0, NAN, NAN])
    fct = failure_counted_time(runs, factor=5.0)
    got = fct[runs["strategy"] == "fastest_C"].to_numpy()
    np.testing.assert_array_equal(got, [100.0, 450.0, NAN])
    np.testing.assert_array_equal(fct[runs["strategy"] == "oracle"].to_numpy(), [80, 90, NAN])
    assert fct.name == FAILURE_COUNTED
    assert fct.index.equals(runs.index)
    for bad in (1.0, 0.5, NAN, math.inf):
        with pytest.raises(InputError, match="factor"):
            failure_counted_time(runs, bad)
    with pytest.raises(InputError, match="oracle_time_s"):
        failure_counted_time(runs.drop(columns="oracle_time_s"), 5.0)


def test_in_view_share_is_exposure_over_time_of_arrived_runs() -> None:
    runs = table([80.0, 90.0], fastest_C=[120.0, NAN])
    runs.loc[0, "exposure_s"] = 20.0  # the oracle in r0: 20 s of 80 s in view
    out = with_derived_columns(runs, 5.0)
    share = out[IN_VIEW_SHARE].to_numpy()
    np.testing.assert_allclose(share, [0.25, 1 / 3, 1 / 3, NAN])
    assert FAILURE_COUNTED in out and IN_VIEW_SHARE not in runs  # a copy


# --------------------------------------------------------------------------- paired


def test_paired_mean_and_se_by_hand_and_against_ttest_rel() -> None:
    a = [10.0, 12.0, 15.0, 11.0, 20.0]
    b = [9.0, 10.0, 14.0, 9.0, NAN]  # the baseline failed in r4: left out of time_s
    runs = table([5.0] * 5, hyperpath_adaptive=a, fastest_C=b)
    res = paired(runs, "hyperpath_adaptive", "fastest_C", "time_s")
    # d = 1, 2, 1, 2: mean 1.5, sd = sqrt(4 * 0.25 / 3) = sqrt(1/3), se = sd / 2
    se = math.sqrt(1 / 3) / 2
    assert res["n"] == 4
    assert res["mean_strategy"] == pytest.approx(12.0)
    assert res["mean_baseline"] == pytest.approx(10.5)
    assert res["mean_difference"] == pytest.approx(1.5)
    assert res["se"] == pytest.approx(se)
    assert res["ci95_low"] == pytest.approx(1.5 - T975[3] * se)
    assert res["ci95_high"] == pytest.approx(1.5 + T975[3] * se)
    assert res["ratio"] == pytest.approx(48 / 42)
    ref = stats.ttest_rel(a[:4], b[:4])
    assert res["t"] == pytest.approx(ref.statistic)
    assert res["t"] == pytest.approx(1.5 / se)
    assert res["p_value"] == pytest.approx(ref.pvalue)


def test_paired_se_is_smaller_than_unpaired_on_correlated_data() -> None:
    rng = np.random.default_rng(3)
    hard = rng.uniform(100, 300, 50)  # what a realization costs every strategy
    a = hard + rng.normal(5, 2, 50)
    b = hard + rng.normal(0, 2, 50)
    runs = table(list(hard * 0.9), s=list(a), base=list(b))
    res = paired(runs, "s", "base", "time_s")
    unpaired = math.sqrt(a.var(ddof=1) / 50 + b.var(ddof=1) / 50)
    assert res["se_unpaired"] == pytest.approx(unpaired)
    assert res["se"] == pytest.approx((a - b).std(ddof=1) / math.sqrt(50))
    assert res["se"] is not None and res["se"] < unpaired / 5


def test_paired_undefined_parts_are_none() -> None:
    one = paired(table([5.0, 5.0], s=[7.0, NAN], base=[6.0, 6.0]), "s", "base", "time_s")
    assert one["n"] == 1 and one["mean_difference"] == pytest.approx(1.0)
    assert one["se"] is None and one["ci95_low"] is None and one["t"] is None
    same = paired(table([5.0] * 3, s=[7.0, 8.0, 9.0], base=[6.0, 7.0, 8.0]), "s", "base", "time_s")
    assert same["se"] == 0.0 and same["ci95_low"] == same["ci95_high"] == pytest.approx(1.0)
    assert same["t"] is None and same["p_value"] is None
    none = paired(table([5.0], s=[NAN], base=[6.0]), "s", "base", "time_s")
    assert none["n"] == 0 and none["mean_difference"] is None and none["ratio"] is None
    zero = table([5.0] * 2, s=[7.0, 8.0], base=[6.0, 7.0])
    zero.loc[zero["strategy"] == "base", "exposure_s"] = 0.0  # the baseline never in view
    assert paired(zero, "s", "base", "exposure_s")["ratio"] is None


def test_paired_rejects_tables_that_are_not_paired() -> None:
    runs = table([5.0, 5.0], s=[7.0, 8.0], base=[6.0, 7.0])
    with pytest.raises(InputError, match="no row for realization"):
        paired(runs.drop(index=5), "s", "base", "time_s")  # base in r1
    with pytest.raises(InputError, match="more than one row"):
        paired(pd.concat([runs, runs.iloc[[2]]]), "s", "base", "time_s")
    with pytest.raises(InputError, match="no strategy 'priced_route'"):
        paired(runs, "s", "priced_route", "time_s")
    with pytest.raises(InputError, match="different"):
        paired(runs, "s", "s", "time_s")
    with pytest.raises(InputError, match="missing column"):
        paired(runs, "s", "base", FAILURE_COUNTED)


# --------------------------------------------------------------------------- McNemar


def test_mcnemar_counts_and_exact_p_value_by_hand() -> None:
    # 14 realizations with a route: 8 only the strategy arrives, 2 only the baseline,
    # 3 both, 1 neither; then 2 without a route (left out).
    ok, no = 50.0, NAN
    s = [ok] * 8 + [no] * 2 + [ok] * 3 + [no] + [no] * 2
    base = [no] * 8 + [ok] * 2 + [ok] * 3 + [no] + [no] * 2
    runs = table([40.0] * 14 + [NAN] * 2, s=s, base=base)
    res = mcnemar(runs, "s", "base")
    assert (res["n"], res["b"], res["c"]) == (14, 8, 2)
    # P(X <= 2 | 10, 1/2) = (1 + 10 + 45) / 1024, twice for two sides
    assert res["p_value"] == pytest.approx(112 / 1024)
    assert res["p_value"] == pytest.approx(stats.binomtest(8, 10, 0.5).pvalue)
    assert res["arrived_difference"] == pytest.approx(6 / 14)
    reverse = mcnemar(runs, "base", "s")
    assert (reverse["b"], reverse["c"], reverse["p_value"]) == (2, 8, res["p_value"])
    tie = mcnemar(table([40.0] * 2, s=[ok, no], base=[ok, no]), "s", "base")
    assert (tie["b"], tie["c"], tie["p_value"]) == (0, 0, 1.0)


# --------------------------------------------------------------------------- bootstrap


def test_bootstrap_tail_differences_by_hand_reproducible_and_covered() -> None:
    # 20 realizations: CVaR90 is the mean of the 2 largest values.
    base = np.arange(1.0, 21.0)
    s = 2 * base
    runs = with_derived_columns(table(list(base / 2), s=list(s), base=list(base)), 5.0)
    cvar = paired_bootstrap(runs, "s", "base", FAILURE_COUNTED, "cvar90", resamples=500)
    assert (cvar["strategy"], cvar["baseline"]) == (39.0, 19.5)
    assert cvar["difference"] == pytest.approx(19.5)
    p95 = paired_bootstrap(runs, "s", "base", FAILURE_COUNTED, "p95", resamples=500)
    # numpy's linear percentile: position 0.95 * 19 = 18.05 between 19 and 20
    assert p95["baseline"] == pytest.approx(19.05)
    assert p95["difference"] == pytest.approx(38.1 - 19.05)

    # A noisier table with failures: same seed, same numbers; interval around the estimate.
    rng = np.random.default_rng(7)
    oracle = rng.uniform(100, 200, 60)
    a = np.where(rng.random(60) < 0.1, NAN, oracle * rng.uniform(1.0, 1.6, 60))
    b = np.where(rng.random(60) < 0.2, NAN, oracle * rng.uniform(1.0, 2.0, 60))
    runs = with_derived_columns(table(list(oracle), s=list(a), base=list(b)), 5.0)
    for stat in ("p95", "cvar90"):
        first = paired_bootstrap(runs, "s", "base", FAILURE_COUNTED, stat, seed=11)
        again = paired_bootstrap(runs, "s", "base", FAILURE_COUNTED, stat, seed=11)
        other = paired_bootstrap(runs, "s", "base", FAILURE_COUNTED, stat, seed=12)
        assert first == again
        assert first["ci95_low"] != other["ci95_low"] or first["se"] != other["se"]
        assert first["resamples"] == 1000 and first["n"] == 60
        assert first["ci95_low"] is not None and first["ci95_high"] is not None
        assert first["difference"] is not None
        assert first["ci95_low"] <= first["difference"] <= first["ci95_high"]
        assert first["se"] is not None and first["se"] > 0
    with pytest.raises(InputError, match="statistic"):
        paired_bootstrap(runs, "s", "base", FAILURE_COUNTED, "median")
    with pytest.raises(InputError, match="resamples"):
        paired_bootstrap(runs, "s", "base", FAILURE_COUNTED, "p95", resamples=0)


# --------------------------------------------------------------------------- compare


def test_compare_is_json_without_nan_and_matches_the_parts() -> None:
    oracle = [100.0, 120.0, NAN, 90.0, 110.0, 130.0]
    runs = table(
        oracle,
        hyperpath_adaptive=[110.0, 130.0, NAN, 100.0, NAN, 150.0],
        fastest_C=[105.0, NAN, NAN, 95.0, 200.0, 140.0],
    )
    runs.loc[runs["strategy"] == "fastest_C", "exposure_s"] = 0.0  # ratio undefined
    runs["strategy"] = runs["strategy"].astype("category")
    out = compare(runs, resamples=200)
    text = json.dumps(out, allow_nan=False)
    assert json.loads(text) == out
    assert set(out) == {"oracle", "hyperpath_adaptive", "fastest_C"}
    assert out["fastest_C"] == {}  # not against itself; priced_route is absent
    got = out["hyperpath_adaptive"]["fastest_C"]
    assert set(got) == {
        "arrived", "failure_counted_time_s", "time_s", "exposure_s", "in_view_share",
        "failure_counted_time_s_p95", "failure_counted_time_s_cvar90",
    }  # fmt: skip
    derived = with_derived_columns(runs, 5.0)
    assert got["failure_counted_time_s"] == paired(
        derived, "hyperpath_adaptive", "fastest_C", FAILURE_COUNTED
    )
    # Five realizations with a route; the strategy failed in r4 (5 × 110 s), the baseline in r1.
    fct = got["failure_counted_time_s"]
    assert fct["n"] == 5
    assert fct["mean_difference"] == pytest.approx((5 + (130 - 600) + 5 + (550 - 200) + 10) / 5)
    assert got["time_s"]["n"] == 3
    assert got["exposure_s"]["ratio"] is None
    assert (got["arrived"]["b"], got["arrived"]["c"]) == (1, 1)
    assert got["failure_counted_time_s_cvar90"]["resamples"] == 200


# --------------------------------------------------------------------------- missions


def test_across_missions_t_interval_by_hand() -> None:
    res = across_missions([0.9, 1.0, 1.1])
    se = 0.1 / math.sqrt(3)
    assert res["n"] == 3 and res["excluded"] == 0
    assert res["mean"] == pytest.approx(1.0)
    assert res["se"] == pytest.approx(se)
    assert res["ci95_low"] == pytest.approx(1.0 - T975[2] * se)
    assert res["ci95_high"] == pytest.approx(1.0 + T975[2] * se)
    one = across_missions([0.8, None, NAN])
    assert (one["n"], one["excluded"], one["mean"]) == (1, 2, 0.8)
    assert one["se"] is None and one["ci95_low"] is None and one["ci95_high"] is None
    assert across_missions([])["mean"] is None
    with pytest.raises(InputError, match="infinite"):
        across_missions([1.0, math.inf])


# --------------------------------------------------------------------------- soil


@pytest.mark.parametrize(
    ("n", "p", "u", "wet"),
    [
        (10, 0.5, 0.0, 5),
        (100, 0.29, 0.0, 29),  # 0.29 * 100 is 28.999999999999996 in floating point
        (100, 0.29, 0.999999, 29),
        (9, 1 / 3, 0.999, 3),
        (7, 0.3, 0.5, 2),  # floor(2.1 + 0.5)
        (7, 0.3, 0.95, 3),  # floor(2.1 + 0.95)
        (12, 0.0, 0.4, 0),
        (12, 1.0, 0.4, 12),
        (0, 0.5, 0.3, 0),
    ],
)
def test_stratified_wet_counts_are_exact(n: int, p: float, u: float, wet: int) -> None:
    w = stratified_wet(n, p, u)
    assert w.dtype == bool and w.shape == (n,)
    assert int(w.sum()) == wet


def test_stratified_wet_every_hundredth_and_pattern() -> None:
    for k in range(101):
        for u in (0.0, 0.5, 1 - 2**-53):
            assert int(stratified_wet(100, k / 100, u).sum()) == k
    # F(k) = floor(k/4 + 0.6) = 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3: wet at r = 1, 5, 9
    np.testing.assert_array_equal(np.flatnonzero(stratified_wet(10, 0.25, 0.6)), [1, 5, 9])
    np.testing.assert_array_equal(stratified_wet(6, 0.5, 0.0), [0, 1, 0, 1, 0, 1])


def test_stratified_wet_is_prefix_stable_and_unbiased() -> None:
    for p, u in ((0.3, 0.17), (0.29, 0.0), (0.5, 0.75), (0.123, 0.999)):
        np.testing.assert_array_equal(stratified_wet(250, p, u)[:100], stratified_wet(100, p, u))
    # Over u uniform on [0, 1) every realization is wet with probability p.
    grid = (np.arange(1000) + 0.5) / 1000
    share = np.mean([stratified_wet(20, 0.3, u) for u in grid], axis=0)
    np.testing.assert_allclose(share, 0.3, atol=1e-3)


def test_stratified_wet_rejects_bad_arguments() -> None:
    for n, p, u in ((-1, 0.5, 0.0), (5, 1.5, 0.0), (5, -0.1, 0.0), (5, 0.5, 1.0), (5, 0.5, NAN)):
        with pytest.raises(InputError):
            stratified_wet(n, p, u)
