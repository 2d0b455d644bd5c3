"""Pareto fronts: exact against brute force (random and tied data), constraints, reference gains."""
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from suspsweep.pareto import compare_to_reference, front_extremes, front_mask, front_mask_2d, pareto_fronts


def brute(v):
    v = np.asarray(v, float)
    n = len(v)
    out = np.ones(n, bool)
    for i in range(n):
        for j in range(n):
            if np.all(v[j] <= v[i]) and np.any(v[j] < v[i]):
                out[i] = False
                break
    return out


small_ints = st.integers(0, 6).map(float)  # few distinct values: many ties and duplicates


@settings(max_examples=300, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 40), st.just(2)), elements=small_ints))
def test_2d_front_equals_brute_force_on_tied_data(v):
    np.testing.assert_array_equal(front_mask_2d(v[:, 0], v[:, 1]), brute(v))


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 60), st.just(2)),
              elements=st.floats(-1e3, 1e3, allow_nan=False)))
def test_2d_front_equals_brute_force_on_random_data(v):
    np.testing.assert_array_equal(front_mask_2d(v[:, 0], v[:, 1]), brute(v))


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 30), st.integers(1, 4)), elements=small_ints))
def test_nd_front_equals_brute_force(v):
    np.testing.assert_array_equal(front_mask(v), brute(v))


def test_duplicates_on_the_front_are_all_kept():
    v = np.array([[1.0, 2.0], [1.0, 2.0], [2.0, 1.0], [2.0, 3.0]])
    assert list(front_mask_2d(v[:, 0], v[:, 1])) == [True, True, True, False]


def _results():
    rng = np.random.default_rng(1)
    rows = []
    for model, shift in (("standard", 0.0), ("type2", -0.05)):
        for _ in range(60):
            x = rng.uniform(500, 1100)
            rows.append({"model": model, "fdyn_rms": x, "zc_iso_rms": 300 / x + shift + rng.uniform(0, 0.2),
                         "zcw_rms": rng.uniform(0.005, 0.02), "status": "ok",
                         "safety_ok": x < 900, "travel_ok": True})
    rows.append({"model": "type2", "fdyn_rms": 1.0, "zc_iso_rms": 0.01, "zcw_rms": 0.01, "status": "diverged",
                 "safety_ok": False, "travel_ok": False})
    return pd.DataFrame(rows)


def test_fronts_ignore_bad_status_and_honour_constraints():
    df = _results()
    fr = pareto_fronts(df)
    assert (fr["status"] == "ok").all() and fr["fdyn_rms"].min() > 1.0
    feas = pareto_fronts(df, feasible_only=True)
    assert feas["safety_ok"].all()
    # each front is ordered from its comfort end
    for _, g in fr.groupby("model"):
        assert list(g["front_index"]) == list(range(len(g)))
        assert g["zc_iso_rms"].is_monotonic_increasing and g["fdyn_rms"].is_monotonic_decreasing


def test_third_objective_keeps_more_points():
    df = _results()
    two = pareto_fronts(df)
    three = pareto_fronts(df, ["fdyn_rms", "zc_iso_rms", "zcw_rms"])
    assert len(three) >= len(two)
    assert set(map(tuple, two[["fdyn_rms", "zc_iso_rms"]].to_numpy())) <= set(map(tuple, three[["fdyn_rms", "zc_iso_rms"]].to_numpy()))


def test_gains_against_standard():
    fr = pareto_fronts(_results())
    t = compare_to_reference(fr).set_index("model")
    c, s = front_extremes(fr[fr.model == "type2"])
    cs, ss = front_extremes(fr[fr.model == "standard"])
    assert t.loc["type2", "comfort_gain"] == pytest.approx(1 - c["zc_iso_rms"] / cs["zc_iso_rms"])
    assert t.loc["standard", "comfort_gain"] == 0.0
    with pytest.raises(ValueError, match="no column 'nope'"):
        pareto_fronts(_results(), ["fdyn_rms", "nope"])


def test_hypervolume_of_a_staircase_by_hand():
    """Three points (1, 3), (2, 2), (3, 1) against (4, 4): strips of 1 x 1, 1 x 2 and 1 x 3."""
    from suspsweep.pareto import front_hypervolumes, hypervolume, reference_point

    pts = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])
    assert hypervolume(pts, np.array([4.0, 4.0])) == pytest.approx(6.0)
    assert hypervolume(np.vstack([pts, [[5.0, 0.5]]]), np.array([4.0, 4.0])) == pytest.approx(6.0)  # beyond ref
    np.testing.assert_allclose(reference_point(pts), [3.2, 3.2])
    fronts = pd.DataFrame({"model": ["a"] * 3 + ["b"], "x": [1.0, 2.0, 3.0, 1.0], "y": [3.0, 2.0, 1.0, 1.0]})
    ref, hv = front_hypervolumes(fronts, ["x", "y"])
    np.testing.assert_allclose(ref, [3.2, 3.2])
    assert hv["b"] == pytest.approx(2.2 * 2.2) and hv["a"] < hv["b"]
