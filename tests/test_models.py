"""Force laws: parameter resolution, Type 2 gains, and the semi-active laws' power sign."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from suspsweep import kernel, models, roads
from suspsweep.models import ModelError, resolve_params, type2_gains
from suspsweep.simulate import run_points, simulate_one
from suspsweep.vehicle import Vehicle, whitlock_vehicle

from conftest import make_config

SA = {"sa_nominal": models.LAW_SA_NOMINAL, "sa_force": models.LAW_SA_FORCE,
      "sa_resistance": models.LAW_SA_RESISTANCE}
finite = st.floats(-2.0, 2.0, allow_nan=False)


def _damper_force(vehicle, kind, params, zcw, vc, vw):
    law, coef = models.kernel_coefficients(vehicle, kind, params)
    res = kernel._rhs(law, coef, 0.0, 0.0, 1 / vehicle.mc, 1 / vehicle.mw, vehicle.cw, vehicle.dw, 1 / vehicle.T,
                      zcw, vc, 0.0, vw, 0.0, 0.0)
    return res[6], res[5]


@settings(max_examples=300, deadline=None)
@given(kind=st.sampled_from(sorted(SA)), vc=finite, vw=finite, zcw=st.floats(-0.1, 0.1),
       ratio=st.floats(0.0, 6.0), fmax=st.one_of(st.just(math.inf), st.floats(10.0, 5000.0)))
def test_semi_active_laws_never_deliver_power(kind, vc, vw, zcw, ratio, fmax):
    """Second paper: a semi-active damper only dissipates, F * vrel >= 0 in every state."""
    v = Vehicle()
    p = {"Ba_ratio": ratio, "F_max": fmax}
    if kind == "sa_resistance":
        p["B_max"] = 8000.0
    fd, fcw = _damper_force(v, kind, p, zcw, vc, vw)
    vrel = vc - vw
    assert fd * vrel >= 0.0
    assert abs(fd) <= fmax
    assert fcw == pytest.approx(-v.c_phys * zcw - fd)


@settings(max_examples=200, deadline=None)
@given(vc=finite, vw=finite, ratio=st.floats(0.0, 6.0), bmin=st.floats(0.0, 500.0), bmax=st.floats(600.0, 9000.0))
def test_resistance_law_stays_between_its_coefficient_limits(vc, vw, ratio, bmin, bmax):
    v = Vehicle()
    fd, _ = _damper_force(v, "sa_resistance", {"Ba_ratio": ratio, "B_min": bmin, "B_max": bmax}, 0.0, vc, vw)
    vrel = vc - vw
    if vc * vrel > 0:
        assert bmin * abs(vrel) - 1e-9 <= abs(fd) <= bmax * abs(vrel) + 1e-9
    else:
        assert fd == pytest.approx(v.d_phys * vrel)


def test_skyhook_active_needs_power_somewhere():
    v = Vehicle()
    fd, _ = _damper_force(v, "skyhook_active", {"Ba_ratio": 2.0}, 0.0, 0.5, 0.6)  # vrel < 0, V1 > 0
    assert fd * (0.5 - 0.6) < 0


def test_damper_power_metric_on_a_road():
    """Closed loop on a Redfield-Karnopp road: semi-active laws report P+ = 0 exactly and never a
    positive instantaneous power; the active skyhook does need power."""
    cfg = make_config(vehicle={"mc": 267, "mw": 36.6, "cw": 187000, "c_phys": 18400, "d_phys": 1398},
                      road={"kind": "redfield_karnopp", "iso_class": "C", "speed_kmh": 64.0, "seed": 3},
                      simulation={"dt": 0.001, "duration": 20, "t_settle": 2})
    for kind in SA:
        res = simulate_one(cfg, kind, {"Ba_ratio": 2.0}, record=True)
        assert res.metrics["p_plus"] == 0.0
        assert res.timeseries["p_act"].max() <= 0.0
        assert res.metrics["fa_max"] > 0.0
    sky = simulate_one(cfg, "skyhook_active", {"Ba_ratio": 2.0})
    assert sky.metrics["p_plus"] > 0.0


def test_semi_active_laws_without_gain_are_the_passive_car():
    v = Vehicle()
    road = roads.white_velocity(20000, 1e-3, 50.0, 64e-6, seed=4)
    ref = run_points(v, road, 1.0, [("passive", {})])[0]
    for kind in ("skyhook_active",) + tuple(SA):
        got = run_points(v, road, 1.0, [(kind, {"Ba": 0.0})])[0]
        for key in ("zc_acc_rms", "zc_iso_rms", "fdyn_rms", "zcw_rms"):
            assert got[key] == pytest.approx(ref[key], rel=1e-12), (kind, key)


def test_force_controlled_damping_attenuates_travel_whitlock():
    """Second paper, Figs. S-4: force-controlled damping (Ba > 0) attenuates the suspension travel
    compared with Ba = 0, and the largest gain is the step from 0 to 1 Bp. (The paper also reads a
    further, smaller attenuation up to 4 Bp off 10 s position plots; here the travel is smallest
    near 2 Bp and rises slightly after: see docs/model.md.)"""
    v = whitlock_vehicle()
    road = roads.redfield_karnopp(60000, 1e-3, 17.78, roads.iso8608_gd("C"), seed=11)
    res = run_points(v, road, 5.0, [("sa_force", {"Ba_ratio": r}) for r in (0, 1, 2, 3, 4)])
    zcw = np.array([r["zcw_rms"] for r in res])
    assert np.all(zcw[1:] < zcw[0]), zcw
    steps = np.abs(np.diff(zcw))
    assert steps[0] == steps.max(), zcw
    fa = np.array([r["fa_max"] for r in res])
    assert fa[0] == 0.0 and np.all(np.diff(fa) > 0)  # actuator force grows with Ba (Fig. S-5)


def test_resolve_params_defaults_and_errors(vehicle):
    p = resolve_params(vehicle, "type2", {"fc_low": 0.9})
    assert p == {"fc_low": 0.9, "Dc_low": pytest.approx(0.21), "Dc_high": pytest.approx(0.21)}
    p = resolve_params(vehicle, "sa_force", {"Ba_ratio": 2.0})
    assert p["Ba"] == pytest.approx(2.0 * vehicle.d_phys) and p["Bp"] == pytest.approx(vehicle.d_phys)
    with pytest.raises(ModelError, match="takes no parameter 'fc'"):
        resolve_params(vehicle, "type2", {"fc": 1.0})
    with pytest.raises(ModelError, match="either Ba or Ba_ratio"):
        resolve_params(vehicle, "sa_force", {"Ba": 1.0, "Ba_ratio": 1.0})
    assert resolve_params(vehicle, "sa_force", p) == p  # a resolved set round-trips
    with pytest.raises(ModelError, match="unknown model kind"):
        resolve_params(vehicle, "type3", {})


def test_type2_gains_without_division(vehicle):
    """dc = 0 or dd = 0 must work: K1 = dc - T w^2 dd, K2 = dd + T dc (SPEC 2)."""
    T, w = vehicle.T, 2 * math.pi * vehicle.f_scale_hz
    k1, k2 = type2_gains(vehicle, vehicle.c_phys, 3000.0, 1000.0)
    assert k1 == pytest.approx(-T * w * w * 2000.0) and k2 == pytest.approx(2000.0)
    k1, k2 = type2_gains(vehicle, vehicle.c_phys + 5000.0, 1000.0, 1000.0)
    assert k1 == pytest.approx(5000.0) and k2 == pytest.approx(T * 5000.0)


def test_whitlock_vehicle_explicit_constants():
    v = whitlock_vehicle()
    assert v.c_phys == 18400.0 and v.d_phys == 1398.0
    assert v.fc_passive == pytest.approx(math.sqrt(18400 / 267) / (2 * math.pi))


def test_semi_active_law_with_zero_passive_damping_resolves_twice(vehicle):
    """Bp = 0 makes Ba_ratio NaN; a resolved set must resolve again (simulate resolves twice)."""
    from suspsweep.models import resolve_params

    p = resolve_params(vehicle, "sa_nominal", {"Bp": 0.0, "Ba": 3000.0})
    assert math.isnan(p["Ba_ratio"])
    again = resolve_params(vehicle, "sa_nominal", p)
    assert again["Ba"] == 3000.0 and again["Bp"] == 0.0


def test_simulate_cli_semi_active_with_zero_passive_damping():
    """The issue's reproduction: `simulate ... --model sa_nominal --set Bp=0 --set Ba=3000`."""
    from typer.testing import CliRunner

    from suspsweep.cli import app

    res = CliRunner().invoke(app, ["simulate", "configs/whitlock_semiactive.yaml", "--model", "sa_nominal",
                                   "--set", "Bp=0", "--set", "Ba=3000", "--set", "simulation.duration=3",
                                   "--set", "simulation.t_settle=1"])
    assert res.exit_code == 0, res.output
    assert "status" in res.output and "ok" in res.output
