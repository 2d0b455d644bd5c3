"""Linear analysis: published eigenvalues, the defining properties of the reference models,
frequency responses against simulated sine responses, RK4 stability and accuracy limits."""
import math

import numpy as np
import pytest

from suspsweep.physics import linear
from suspsweep.errors import ModelError
from suspsweep.physics.vehicle import whitlock_vehicle, stiffness_from_frequency, damping_from_ratio

# Whitlock (1994), "Model Analysis": passive damping Bp only
WHITLOCK_PUBLISHED = np.array([-19.5036 + 70.6379j, -2.21274 + 7.8914j])


def _upper(ev):
    ev = ev[ev.imag > 0]
    return ev[np.argsort(-np.abs(ev))]


def test_whitlock_eigenvalues():
    """The second paper's car (Table 1 there) gives -19.49 +- 71.15j and -2.226 +- 7.729j with the
    correct equations of motion. Published: -19.5036 +- 70.6379j, -2.21274 +- 7.8914j. Real parts
    agree within 0.7 %, imaginary parts within 0.8 % (wheel) and 2.1 % (body): see docs/model.md.
    Tolerance 2.5 %: the size of the difference found, not a fit."""
    ev = _upper(linear.eigenvalues(whitlock_vehicle(), "passive"))
    assert ev.size == 2
    rel = np.abs(ev - WHITLOCK_PUBLISHED) / np.abs(WHITLOCK_PUBLISHED)
    assert np.all(rel < 0.025), rel
    np.testing.assert_allclose(ev.real, WHITLOCK_PUBLISHED.real, rtol=0.01)
    np.testing.assert_allclose(ev.imag, WHITLOCK_PUBLISHED.imag, rtol=0.025)


def test_whitlock_printed_matrix_has_sign_errors():
    """Row 4 of the printed state matrix reads -K1/M2, -DC/M2; taken verbatim it puts the body
    mode further from the published values than the correct signs do."""
    M1, M2, K1, K2, B = 267.0, 36.6, 18_400.0, 187_000.0, 1_398.0
    printed = np.array([[0, 1, 0, 0], [-K1 / M1, -B / M1, K1 / M1, B / M1], [0, 0, 0, 1],
                        [-K1 / M2, -B / M2, -(K1 + K2) / M2, -B / M2]])
    ev_printed = _upper(np.linalg.eigvals(printed))
    ev_ours = _upper(linear.eigenvalues(whitlock_vehicle(), "passive"))
    err_printed = np.abs(ev_printed - WHITLOCK_PUBLISHED)
    err_ours = np.abs(ev_ours - WHITLOCK_PUBLISHED)
    assert np.all(err_ours < err_printed)


def test_passive_car_natural_frequency_and_damping(vehicle):
    """First paper, Sect. 2.1: fc,p = sqrt(cc/mc)/(2 pi) ~ 1.1 Hz and Dc,p ~ 0.21 (chassis alone).
    Coupled to the tire the body mode sits at 1.057 Hz with damping 0.184: the tire spring in
    series softens the suspension by cw/(c+cw) and the wheel moves with the damper."""
    assert vehicle.fc_passive == pytest.approx(1.1, rel=1e-12)
    assert vehicle.Dc_passive == pytest.approx(0.21, rel=1e-12)
    body = min(linear.eigenvalues(vehicle, "passive"), key=abs)
    f, zeta = linear.modal_frequency_damping(body)
    series = math.sqrt(vehicle.c_phys * vehicle.cw / (vehicle.c_phys + vehicle.cw) / vehicle.mc) / (2 * math.pi)
    assert f == pytest.approx(1.1, rel=0.05)
    assert f == pytest.approx(series, rel=0.01)
    assert zeta == pytest.approx(0.21, rel=0.15)


@pytest.mark.parametrize("fc_low, Dc_low, Dc_high", [
    (0.8, 0.7, 0.1), (1.4, 0.2, 0.6),
    (1.1, 0.5, 0.1),   # fc_low = fc_phys: dc = 0
    (0.9, 0.3, 0.3),   # Dc_low = Dc_high: dd = 0
    (1.1, 0.3, 0.3),   # both
])
def test_type2_realises_c_low_and_d_low_at_f_scale(vehicle, fc_low, Dc_low, Dc_high):
    """First paper eq. 14: -Re = c_low and -Im = w d_low at w = 2 pi f_scale, exactly."""
    p = {"fc_low": fc_low, "Dc_low": Dc_low, "Dc_high": Dc_high}
    k = linear.complex_stiffness(vehicle, "type2", p, vehicle.f_scale_hz)
    c_low = stiffness_from_frequency(vehicle.mc, fc_low)
    d_low = damping_from_ratio(Dc_low, c_low, vehicle.mc)
    w = 2 * math.pi * vehicle.f_scale_hz
    assert k.real == pytest.approx(c_low, rel=1e-12)
    assert k.imag / w == pytest.approx(d_low, rel=1e-12, abs=1e-9)


def test_type2_honours_f_scale(vehicle):
    v = vehicle.with_(f_scale=2.0)
    p = {"fc_low": 0.9, "Dc_low": 0.5, "Dc_high": 0.1}
    k = linear.complex_stiffness(v, "type2", p, 2.0)
    assert k.real == pytest.approx(stiffness_from_frequency(v.mc, 0.9), rel=1e-12)


def test_type1_filters_low_and_high_bands(vehicle):
    """Type 1: stiffness -> c_low below the cut-off and -> c_phys far above it (eqs. 7-10)."""
    p = {"fc_low": 0.8, "Dc_low": 0.5, "Dc_high": 0.1}
    c_low = stiffness_from_frequency(vehicle.mc, 0.8)
    assert linear.complex_stiffness(vehicle, "type1", p, 1e-4).real == pytest.approx(c_low, rel=1e-6)
    hi = linear.complex_stiffness(vehicle, "type1", p, 500.0)
    d_high = damping_from_ratio(0.1, c_low, vehicle.mc)
    assert hi.imag / (2 * math.pi * 500.0) == pytest.approx(d_high, rel=0.01)


@pytest.mark.parametrize("kind", ["type1", "type2"])
@pytest.mark.parametrize("output", ["zc_acc", "fdyn", "zcw"])
def test_frequency_selective_models_collapse_to_standard(vehicle, kind, output):
    """With fc_low = fc_phys and Dc_low = Dc_high = Dc both frequency-selective models are the
    standard model (fc_phys, Dc): identical frequency responses."""
    f = np.linspace(0.1, 30, 120)
    Dc = 0.35
    h_sel = linear.frequency_response(vehicle, kind, {"fc_low": vehicle.fc_passive, "Dc_low": Dc, "Dc_high": Dc}, f, output)
    h_std = linear.frequency_response(vehicle, "standard", {"fc": vehicle.fc_passive, "Dc": Dc}, f, output)
    np.testing.assert_allclose(h_sel, h_std, rtol=1e-10)


def test_frequency_response_static_limits(vehicle):
    """At low frequency the car follows the road: Fdyn -> 0, zcw -> 0, and zc''/zg ~ -w^2."""
    f = np.array([1e-3])
    w = 2 * math.pi * f[0]
    assert abs(linear.frequency_response(vehicle, "standard", {}, f, "zc_acc")[0]) == pytest.approx(w * w, rel=1e-3)
    assert abs(linear.frequency_response(vehicle, "standard", {}, f, "zcw")[0]) < 1e-4


def test_nonlinear_model_is_refused(vehicle):
    with pytest.raises(ModelError, match="not linear"):
        linear.state_space(vehicle, "sa_force", {"Ba": 100.0})


@pytest.mark.parametrize("ev", [-1.0 + 0j, -3.0 + 40j, -0.01 + 10j])
def test_rk4_max_dt_is_the_stability_boundary(ev):
    """|R(h ev)| = 1 at the returned step; on the real axis the classic value 2.7853/|ev|."""
    h = linear.rk4_max_dt(ev)
    z = h * ev
    amp = abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)
    assert amp == pytest.approx(1.0, abs=1e-6)
    z2 = 1.01 * h * ev
    assert abs(1 + z2 + z2 ** 2 / 2 + z2 ** 3 / 6 + z2 ** 4 / 24) > 1.0
    if ev.imag == 0:
        assert h * abs(ev) == pytest.approx(2.7853, abs=1e-3)


def test_step_limit_names_the_wheel_hop_mode(vehicle):
    lim = linear.step_limit(vehicle, "standard", {"fc": 1.6, "Dc": 0.7})
    assert lim.mode == "wheel-hop"
    assert 0.01 < lim.dt_max < 0.1
    assert "wheel-hop" in lim.describe() and "dt <=" in lim.describe()


def test_rk4_disk_radius_lies_inside_the_stability_region():
    """The cheap check |lambda| dt <= RK4_DISK_RADIUS must never pass an unstable step."""
    angles = np.linspace(np.pi / 2, np.pi, 721)
    boundary = [linear.rk4_max_dt(complex(np.cos(a), np.sin(a))) for a in angles]
    assert linear.RK4_DISK_RADIUS <= min(boundary)
    assert min(boundary) - linear.RK4_DISK_RADIUS < 1e-3  # and is not needlessly small


def test_oscillator_rms_error_grows_with_the_step_up_to_y_max():
    """The bisection of linear.accurate_dt needs an error that grows with w dt up to Y_MAX (beyond
    it single outputs' errors can cancel by accident, so Y_MAX is refused outright)."""
    zeta = np.r_[np.geomspace(1e-9, 1e-2, 40, endpoint=False), np.linspace(0.01, 1.0, 100)]
    y = np.linspace(0.0, linear.Y_MAX, 301)
    err = linear.oscillator_rms_error(zeta[None, :], y[:, None])
    assert np.all(np.diff(err, axis=0) >= -1e-9)
    assert np.all(err[-1] > linear.RK4_RMS_TOL)  # every limit lies below Y_MAX
    assert np.isinf(linear.oscillator_rms_error(0.5, 1.01 * linear.Y_MAX))
    # small steps: second order, at least the held noise's sinc^2 roll-off, (w dt)^2/24 in rms
    assert 0.02 ** 2 / 24 <= linear.oscillator_rms_error(0.2, 0.02) <= 0.02 ** 2 / 12


def test_accuracy_screen_lies_inside_the_tolerance():
    """Modes with |lambda| dt <= SCREEN_Y and damping >= SCREEN_ZETA are passed without a closer
    look: their bound (oscillator plus Wk biquads, at any dt) must lie well inside RK4_RMS_TOL."""
    zeta = np.r_[np.geomspace(linear.SCREEN_ZETA, 1e-2, 30), np.linspace(0.01, 1.0, 100)]
    y = np.linspace(0.0, linear.SCREEN_Y, 41)
    assert linear.oscillator_rms_error(zeta[None, :], y[:, None]).max() < 0.0025
    for dt in (1e-4, 1e-3, 1e-2):
        f = np.linspace(0.0, linear.SCREEN_Y / (2 * math.pi * dt), 200)
        assert linear.wk_gain_error(f, dt).max() < 0.0025


def test_wk_gain_error_is_the_biquads_own():
    from suspsweep.physics import iso2631

    dt, f = 2e-3, np.array([1.0, 10.0, 27.0, 100.0])
    z = np.exp(2j * math.pi * f * dt)
    h = np.ones(f.shape, dtype=complex)
    for row in iso2631.digital_sos(dt):
        h = h * np.polyval(row[:3], z) / np.polyval(row[3:], z)
    np.testing.assert_allclose(linear.wk_gain_error(f, dt), np.abs(np.abs(h) / iso2631.weighting_gain(f) - 1),
                               rtol=1e-6, atol=1e-12)


ACCURACY_POINTS = [
    ({}, "standard", {"fc": 1.2, "Dc": 0.3}),
    ({}, "type1", {"fc_low": 1.6, "Dc_low": 0.7, "Dc_high": 0.0}),
    ({}, "type2", {"fc_low": 0.8, "Dc_low": 0.18, "Dc_high": 0.0}),
    ({}, "standard", {"fc": 1.2, "Dc": 0.01}),
    ({}, "skyhook_active", {"Ba_ratio": 4.0}),
    ({"cw": 2e6}, "passive", {}),
    ({"cw": 2e6, "dw": 300.0}, "type2", {"fc_low": 1.6, "Dc_low": 0.18, "Dc_high": 0.7}),
]


@pytest.mark.parametrize("car, kind, params", ACCURACY_POINTS)
def test_rk4_at_the_accuracy_limit_is_within_one_percent_of_lyapunov(car, kind, params):
    """At the largest step the check accepts, every rms an RK4 run converges to (the kernel's
    recursion solved by the discrete Lyapunov equation, no run-length scatter) lies within
    RK4_RMS_TOL of the exact Lyapunov value; 1 % beyond that step the check refuses."""
    from suspsweep.physics import roads
    from suspsweep.physics.vehicle import Vehicle

    v = Vehicle(**car)
    q = roads.white_velocity_intensity(roads.iso8608_gd("B"), 50.0)
    dt_ok = min(linear.accurate_dt(complex(e)) for e in linear.eigenvalues(v, kind, params))
    assert linear.check_point(v, kind, params, 0.999 * dt_ok) == (True, None)
    stable, limit = linear.check_point(v, kind, params, 1.01 * dt_ok)
    assert stable and limit is not None and limit.dt_ok == pytest.approx(dt_ok)
    exact = linear.stationary_rms(v, kind, params, q)
    rk4 = linear.rk4_stationary_rms(v, kind, params, q, 0.999 * dt_ok)
    for key in linear.RMS_KEYS:
        assert abs(rk4[key] / exact[key] - 1) <= linear.RK4_RMS_TOL, (key, rk4[key], exact[key])


def test_step_check_refuses_the_stable_but_inaccurate_stiff_tire():
    """cw = 2e6: at the stability limit and just below it RK4 is stable but its rms values are
    several times the exact ones; the check refuses both in one line naming the mode."""
    from suspsweep.physics import roads
    from suspsweep.physics.vehicle import Vehicle

    v = Vehicle(cw=2e6)
    dt_stable = linear.step_limit(v, "passive").dt_max
    q = roads.white_velocity_intensity(roads.iso8608_gd("B"), 50.0)
    rk4 = linear.rk4_stationary_rms(v, "passive", {}, q, 0.999 * dt_stable)
    assert rk4["zc_iso_rms"] > 2 * linear.stationary_rms(v, "passive", {}, q)["zc_iso_rms"]
    for dt in (dt_stable, 0.999 * dt_stable):
        stable, limit = linear.check_point(v, "passive", {}, dt)
        text = limit.describe()
        assert stable and limit.mode == "wheel-hop" and "\n" not in text
        assert "27 Hz" in text and "use dt <= 0.00165 s" in text and "within 1 % of exact" in text


def test_an_asymmetric_damper_whose_stiffer_side_fails_the_step_check_is_refused(make_config):
    """Dc = 1, d_tension/d_compression = 3: the mean coefficient's system passes at dt = 1.5 ms
    (its limit is about 2 ms) but the tension side, 1.5 times as damped, needs about 1 ms; the
    sweep is refused naming simulation.dt, and so is the single point. Symmetric: unchanged."""
    from suspsweep.engine.points import preflight
    from suspsweep.errors import SweepError

    models = [{"kind": "standard", "grid": {"fc": [1.3], "Dc": [1.0]}}]
    sim = {"method": "rk4", "dt": 0.0015, "duration": 4, "t_settle": 1}
    sym = make_config(models=models, simulation=sim)
    assert preflight(sym).stable.all()
    assert linear.check_point(sym.vehicle_obj, "standard", {"fc": 1.3, "Dc": 1.0}, 0.0015) == (True, None)
    vehicle = {**sym.to_dict()["vehicle"], "damper_asymmetry": 3.0}
    asym = make_config(models=models, simulation=sim, vehicle=vehicle)
    with pytest.raises(SweepError, match=r"simulation\.dt"):
        preflight(asym)
    stable, limit = linear.check_point(asym.vehicle_obj, "standard", {"fc": 1.3, "Dc": 1.0}, 0.0015)
    assert stable and limit is not None and 0.0009 < linear.step_limit(asym.vehicle_obj, "standard").dt_max
    assert len(linear.bounding_systems(asym.vehicle_obj, "standard", {"fc": 1.3, "Dc": 1.0})) == 2
    # a filtered model (five states per side) and a switching law in the same asymmetric batch
    mixed = make_config(models=[{"kind": "type2", "grid": {"fc_low": [1.0], "Dc_low": [0.3], "Dc_high": [0.3]}},
                                {"kind": "sa_force", "grid": {"Ba_ratio": [1.0]}}],
                        simulation={**sim, "dt": 0.001}, vehicle=vehicle)
    assert preflight(mixed).stable.all()
    assert np.isfinite(linear.decay_times(mixed.vehicle_obj, "type2",
                                          {"fc_low": np.array([1.0]), "Dc_low": np.array([0.3]),
                                           "Dc_high": np.array([0.3])}, 1)).all()


def test_shipped_rk4_configs_pass_the_step_check_at_their_dt():
    from pathlib import Path

    from suspsweep import load_config
    from suspsweep.engine.points import preflight

    configs = Path(__file__).resolve().parents[1] / "configs"
    for path in sorted(configs.glob("*.yaml")):
        cfg = load_config(path)
        if cfg.simulation.method == "rk4":
            assert preflight(cfg).stable.all(), path.name


def test_undamped_points_are_classified_alike_whatever_the_rounding(make_config):
    """Dc = 0 on an undamped tire: the body and wheel modes' real parts are rounding noise
    (+-4e-15 1/s). Every such point is marginal, so not stable, on both paths."""
    from suspsweep.engine.sweep import run_sweep
    from suspsweep.physics.vehicle import Vehicle

    v = Vehicle(dw=0.0)
    for fc in (0.8, 0.9, 1.0, 1.1, 1.2, 1.3):
        assert not linear.is_stable(linear.state_space(v, "standard", {"fc": fc, "Dc": 0.0}))
        assert linear.check_point(v, "standard", {"fc": fc, "Dc": 0.0}, 1e-3) == (False, None)
    assert linear.is_stable(linear.state_space(v, "standard", {"fc": 1.0, "Dc": 1e-4}))
    for method in ("exact", "rk4"):
        cfg = make_config(simulation={"method": method, "dt": 0.001, "duration": 3, "t_settle": 1},
                          models=[{"kind": "standard", "grid": {"fc": [0.8, 0.9, 1.0, 1.1, 1.2, 1.3], "Dc": [0.0]}}])
        assert set(run_sweep(cfg)["status"]) == {"unstable"}, method


def test_batched_exact_rms_equals_bartels_stewart():
    """The block-triangular, eigenbasis Lyapunov solve of many points equals scipy's
    solve_continuous_lyapunov point by point to 1e-9 relative; unstable points are NaN."""
    import numpy as np

    from suspsweep.physics import roads
    from suspsweep.physics.vehicle import Vehicle

    v = Vehicle()
    q = roads.white_velocity_intensity(roads.iso8608_gd("B"), 50.0)
    rng = np.random.default_rng(4)
    cases = {"standard": [{"fc": rng.uniform(0.8, 1.6), "Dc": rng.uniform(0.05, 0.9)} for _ in range(40)] + [{"fc": 1.0, "Dc": 0.0}],
             "type2": [{"fc_low": rng.uniform(0.8, 1.6), "Dc_low": rng.uniform(0.18, 0.7), "Dc_high": rng.uniform(0, 0.7)}
                       for _ in range(40)],
             "type1": [{"fc_low": 1.2, "Dc_low": 0.5, "Dc_high": 0.1}], "passive": [{}],
             "skyhook_active": [{"Ba_ratio": 1.5}]}
    for kind, pts in cases.items():
        ss = [linear.state_space(v, kind, p) for p in pts]
        rms, fallback = linear.stationary_rms_batch(np.array([s.A for s in ss]), np.array([s.B[:, 0] for s in ss]),
                                                    np.array([s.C for s in ss]), q)
        assert not fallback.any()
        for row, p in zip(rms, pts):
            ref = linear.stationary_rms(v, kind, p, q)
            if not np.isfinite(ref["fdyn_rms"]):
                assert np.isnan(row).all()
                continue
            np.testing.assert_allclose(row, [ref[k] for k in linear.RMS_KEYS], rtol=1e-9)


def test_batched_exact_rms_of_a_point_does_not_depend_on_its_batch(monkeypatch):
    """A point's exact rms is the same bits alone, in small batches and in blocks
    (:data:`linear.EXACT_BLOCK`): chunk size and jobs must not change a number."""
    import numpy as np

    from suspsweep.physics.vehicle import Vehicle

    v = Vehicle()
    rng = np.random.default_rng(5)
    ss = [linear.state_space(v, "type2", {"fc_low": rng.uniform(0.8, 1.6), "Dc_low": rng.uniform(0.18, 0.7),
                                          "Dc_high": rng.uniform(0, 0.7)}) for _ in range(40)]
    A, B, C = np.array([s.A for s in ss]), np.array([s.B[:, 0] for s in ss]), np.array([s.C for s in ss])
    whole = linear.stationary_rms_batch(A, B, C, 1e-4)[0]
    for size in (1, 7):
        parts = [linear.stationary_rms_batch(A[i:i + size], B[i:i + size], C[i:i + size], 1e-4)[0] for i in range(0, 40, size)]
        np.testing.assert_array_equal(np.concatenate(parts), whole)
    monkeypatch.setattr(linear, "EXACT_BLOCK", 16)
    np.testing.assert_array_equal(linear.stationary_rms_batch(A, B, C, 1e-4)[0], whole)


def test_batched_exact_rms_flags_ill_conditioned_eigenvectors():
    """A car matrix with a repeated, defective eigenvalue (a Jordan block: its eigenvectors are
    parallel) is not solved in the eigenbasis but flagged for the one-by-one solve; its
    neighbours in the batch are unaffected."""
    import numpy as np

    from suspsweep.physics.vehicle import Vehicle

    v = Vehicle()
    good = linear.state_space(v, "standard", {"fc": 1.2, "Dc": 0.3})
    jordan = good.A.copy()
    jordan[:2, :2] = [[-3.0, 1.0], [0.0, -3.0]]
    jordan[:2, 2:] = 0.0
    A = np.array([good.A, jordan, good.A])
    rms, fallback = linear.stationary_rms_batch(A, np.repeat(good.B[None, :, 0], 3, 0), np.repeat(good.C[None], 3, 0), 1e-4)
    assert fallback.tolist() == [False, True, False]
    assert np.isnan(rms[1]).all() and np.isfinite(rms[[0, 2]]).all()
    np.testing.assert_array_equal(rms[0], rms[2])


def test_batched_exact_rms_survives_an_exactly_singular_eigenvector_matrix(monkeypatch):
    """Where the batched inverse of the eigenvector matrices fails (one exactly singular), the
    solve finds the singular ones by their SVD condition number and gives the same numbers."""
    import numpy as np

    from suspsweep.physics import roads
    from suspsweep.physics.vehicle import Vehicle

    v = Vehicle()
    q = roads.white_velocity_intensity(roads.iso8608_gd("B"), 50.0)
    ss = [linear.state_space(v, "type2", {"fc_low": f, "Dc_low": 0.4, "Dc_high": 0.2}) for f in (0.9, 1.2, 1.5)]
    args = (np.array([s.A for s in ss]), np.array([s.B[:, 0] for s in ss]), np.array([s.C for s in ss]), q)
    want, _ = linear.stationary_rms_batch(*args)
    real_inv, calls = np.linalg.inv, []

    def inv_failing_once(a):
        calls.append(a.shape)
        if len(calls) == 1:
            raise np.linalg.LinAlgError("Singular matrix")
        return real_inv(a)

    monkeypatch.setattr(np.linalg, "inv", inv_failing_once)
    got, fallback = linear.stationary_rms_batch(*args)
    assert len(calls) == 2 and not fallback.any()
    np.testing.assert_array_equal(got, want)


def test_exact_sweep_equals_the_point_by_point_path(make_config):
    """A sweep's exact path (batched) gives the one-by-one Bartels-Stewart numbers to 1e-9, and
    the same status (the undamped Dc = 0 points are unstable in both)."""
    import numpy as np
    import pytest

    from suspsweep.physics.models import params_of_row
    from suspsweep.engine.evaluation import exact_point
    from suspsweep.engine.sweep import run_sweep
    from suspsweep.engine.inputs import white_velocity_q

    cfg = make_config(simulation={"method": "exact"},
                      models=[{"kind": "standard", "grid": {"fc": [0.8, 1.2, 1.6], "Dc": [0.0, 0.2, 0.7]}},
                              {"kind": "type2", "grid": {"fc_low": [0.8, 1.2], "Dc_low": [0.2, 0.7], "Dc_high": [0.0, 0.4]}}])
    df = run_sweep(cfg)
    q = white_velocity_q(cfg)
    for _, row in df.iterrows():
        ref = exact_point(cfg.vehicle_obj, row["model"], params_of_row(row), q)
        assert row["status"] == ref["status"]
        for k in linear.RMS_KEYS:
            if ref["status"] == "ok":
                assert row[k] == pytest.approx(ref[k], rel=1e-9)
            else:
                assert np.isnan(row[k])


@pytest.mark.parametrize("kind, params", [("standard", {"fc": 1.2, "Dc": 0.3}), ("passive", {}),
                                          ("type1", {"fc_low": 1.0, "Dc_low": 0.4, "Dc_high": 0.2}),
                                          ("type2", {"fc_low": 0.9, "Dc_low": 0.3, "Dc_high": 0.1})])
@pytest.mark.parametrize("output", ["zc_acc", "fdyn", "zcw", "zc", "vw"])
def test_frequency_response_is_one_solve_per_frequency_bit_for_bit(vehicle, kind, params, output):
    """The batched solve over every frequency equals solving (s I - A) x = B one frequency at a
    time, as it was written first, to the last bit."""
    import math

    f = np.logspace(-1, math.log10(30.0), 97)
    ss = linear.state_space(vehicle, kind, params)
    n = ss.A.shape[0]
    if output in linear.OUTPUTS:
        c, feed = ss.C[linear.OUTPUTS.index(output)], 0.0
    else:
        weights, feed = linear.MOTION_OUTPUTS[output]
        c = np.zeros(n)
        c[:4] = weights
    one_at_a_time = np.array([2j * math.pi * fk * (c @ np.linalg.solve(2j * math.pi * fk * np.eye(n) - ss.A, ss.B[:, 0])) + feed
                              for fk in f])
    assert np.array_equal(linear.frequency_response(vehicle, kind, params, f, output), one_at_a_time)
    # several outputs from one solve: the same bits
    together = linear.frequency_responses(vehicle, kind, params, f, ("zc_acc", "fdyn", "zcw", "zc", "vw"))
    assert np.array_equal(together[output], one_at_a_time)
