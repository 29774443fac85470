"""Risk aggregation over members, convergence data and the convergence figure."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ugvplan.errors import InputError
from ugvplan.figures.convergence import plot_convergence
from ugvplan.risk import aggregate_risk, convergence


def _members(n_members=60, n_cells=500, n_obs=10, seed=3) -> np.ndarray:
    """Counts whose per-cell probability of being seen varies from 0 to 1."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 1, n_cells) ** 2
    return rng.binomial(n_obs, p[None, :], size=(n_members, n_cells)).astype(np.int32)


def test_hand_computed_example():
    counts = np.array([[0, 2, 5, 0], [1, 0, 5, 0], [0, 0, 4, 0]])
    r = aggregate_risk(counts, 5)
    assert list(r.columns) == ["cell", "R", "p_mean", "p_any", "n_members"]
    assert r["cell"].tolist() == [0, 1, 2, 3]
    assert r["R"].tolist() == pytest.approx([0.2, 0.4, 1.0, 0.0])
    assert r["p_mean"].tolist() == pytest.approx([1 / 15, 2 / 15, 14 / 15, 0.0])
    assert r["p_any"].tolist() == pytest.approx([1 / 3, 1 / 3, 1.0, 0.0])
    assert (r["n_members"] == 3).all()


def test_invariants_on_random_members():
    counts = _members()
    r = aggregate_risk(counts, 10)
    assert len(r) == 500
    assert (r["p_mean"] >= 0).all() and (r["R"] <= 1).all()
    assert (r["R"] >= r["p_mean"] - 1e-15).all()
    assert (r["p_any"] >= r["p_mean"] - 1e-15).all()
    assert (r["p_any"] <= 1).all()
    # cells never seen have all three at 0; cells always fully seen at 1
    never = counts.max(axis=0) == 0
    assert (r.loc[never, ["R", "p_mean", "p_any"]].to_numpy() == 0).all()


def test_convergence_table_and_monotone_R():
    counts = _members()
    conv = convergence(counts, 10, n_sample=50, seed=1)
    assert list(conv.columns) == ["n", "measure", "cell", "value"]
    assert len(conv) == 60 * 3 * 50
    assert set(conv["measure"]) == {"R", "p_mean", "p_any"}
    assert conv["n"].min() == 1 and conv["n"].max() == 60
    wide = conv[conv.measure == "R"].pivot(index="n", columns="cell", values="value")
    assert (np.diff(wide.to_numpy(), axis=0) >= 0).all()  # R never decreases with N
    # the last row equals the aggregation over all members
    agg = aggregate_risk(counts, 10).set_index("cell")
    last = conv[conv.n == 60].pivot(index="cell", columns="measure", values="value")
    for m in ("R", "p_mean", "p_any"):
        assert np.allclose(last[m], agg.loc[last.index, m])
    # the first row is member 0 alone
    first = conv[(conv.n == 1) & (conv.measure == "p_mean")].set_index("cell")["value"]
    assert np.allclose(first, counts[0, first.index] / 10)
    # same seed, same sample; aggregation of a prefix equals the table at that n
    again = convergence(counts, 10, n_sample=50, seed=1)
    pd.testing.assert_frame_equal(conv, again)
    at20 = conv[(conv.n == 20) & (conv.measure == "R")].set_index("cell")["value"]
    assert np.allclose(at20, aggregate_risk(counts[:20], 10)["R"].to_numpy()[at20.index])


def test_R_keeps_rising_while_p_mean_settles():
    # 10 observers, each sees a cell with probability 0.3 in a member
    counts = _members(n_members=400, n_cells=300, seed=8)
    conv = convergence(counts, 10, n_sample=300)
    w = {
        m: conv[conv.measure == m].pivot(index="n", columns="cell", values="value")
        for m in ("R", "p_mean")
    }
    rising_R = (w["R"].loc[400] > w["R"].loc[40]).mean()
    moved_p = (w["p_mean"].loc[400] - w["p_mean"].loc[40]).abs().median()
    assert rising_R > 0.2
    assert moved_p < 0.05


def test_bad_inputs():
    with pytest.raises(InputError, match="n_observers = 0"):
        aggregate_risk(np.zeros((2, 3), dtype=int), 0)
    with pytest.raises(InputError, match=r"outside 0\.\.4"):
        aggregate_risk(np.array([[0, 5]]), 4)
    with pytest.raises(InputError, match="n_members >= 1"):
        aggregate_risk(np.zeros((0, 3), dtype=int), 4)


def test_plot_convergence_writes_a_png(tmp_path):
    conv = convergence(_members(n_members=30), 10, n_sample=40)
    out = plot_convergence(conv, tmp_path / "fig" / "convergence.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
