"""The mechanism columns on Python floats (sweep.flutter.mechanism, issue 27: the per-loading
cost of a 10^7-loading run) against NumPy's own reductions: numpy_sum is np.sum bit for bit,
and a flutter eigenvector's shares, their order and the store energy share are those that
NumPy's arrays give (the energy split of the module docstring, computed here with NumPy)."""

import numpy as np
import pytest

from sweep.flutter.mechanism import ModeIdentity, mechanism, numpy_sum


@pytest.mark.parametrize("n", [0, 1, 2, 3, 5, 7, 8, 9, 15, 16, 17, 63, 128, 129, 200, 301])
def test_numpy_sum_is_numpys_sum_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for _ in range(300):
        a = rng.random(n) * 10.0 ** rng.integers(-8, 4, size=n)  # magnitudes apart: the order shows
        assert numpy_sum(a.tolist()) == float(np.sum(a))


def test_the_shares_and_store_energy_are_numpys():
    rng = np.random.default_rng(7)
    m = 6
    ident = ModeIdentity(
        label=("bending 1", "torsion 1", None, None, "A05", None),
        candidate=("bending 1", "torsion 1", "tip store-03 pitch", None, "A05", None),
        candidate_mac=(0.99, 0.97, 0.61, float("nan"), 0.9, float("nan")),
        store_energy=(0.12, 0.31, 0.77, 0.0, float("nan"), 0.05),
        station=("tip", "tip", "midwing", None, None, "inboard"),
        store=("store-03", "store-03", "store-07", None, None, "store-01"),
    )
    se = np.array([0.12, 0.31, 0.77, 0.0, 0.0, 0.05])
    for _ in range(500):
        q = rng.normal(size=m) * 10.0 ** rng.integers(-3, 2, size=m) + 1j * rng.normal(size=m)
        row = mechanism(q, ident, 10.25)
        e = np.abs(q) ** 2
        share = e / e.sum()
        order = np.argsort(-share, kind="stable")
        assert row["mechanism_modes"][0] == order[0] + 1
        assert row["mechanism_shares"] == [100 * share[i - 1] for i in row["mechanism_modes"]]
        assert row["store_energy_percent"] == 100 * float(np.sum(share * se))
        picked = [i - 1 for i in row["mechanism_modes"]]
        assert picked == order[: len(picked)].tolist()
        weight = share[picked] * se[picked]
        j = picked[int(np.argmax(weight))]
        assert row["dominant_station"] == (ident.station[j] if weight.max() > 0 else None)
        assert row["mechanism"].endswith(" at 10.25 Hz")


def test_no_energy_gives_empty_columns():
    assert mechanism(np.zeros(4, complex), None, 3.0)["mechanism"] is None
    assert mechanism(np.array([np.nan, 1.0]), None, 3.0)["mechanism"] is None
