"""Linear analysis of the quarter car: state space, eigenvalues, exact stationary rms, frequency responses.

Pure numerics, no I/O. States (relative coordinates, first paper Sect. 2.1, plus the filter)::

    x = [zcw, vc, zwg, vw, zl]      zcw = zc - zw, vc = zc', zwg = zw - zg, vw = zw', zl = H_lp zcw

input ``u = zg'`` [m/s]. The frequency-selective models need ``zl``; for the others it is left out
so that :func:`eigenvalues` returns the four quarter-car modes only.

For a white road velocity of two-sided intensity ``q`` [m^2/s], the stationary covariance ``P``
solves ``A P + P A^T + q B B^T = 0`` (scipy.linalg.solve_continuous_lyapunov); every rms is then
``sqrt(C P C^T)``: the ``method: exact`` path of a sweep and the reference the RK4 kernel must meet.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from suspsweep.physics import iso2631
from suspsweep.errors import SuspsweepError
from suspsweep.physics.metrics import EXACT_RMS
from suspsweep.physics.models import (GAIN_FIELDS, LINEAR_KINDS, REFERENCE_MODELS, REGISTRY, LinearGains,
                                      damper_extreme_columns, damper_side_columns, damper_sides,
                                      damper_extremes, linear_gain_columns, linear_gains)
from suspsweep.errors import ModelError
from suspsweep.physics.vehicle import Vehicle

OUTPUTS = ("zc_acc", "fdyn", "zcw")
#: further outputs of :func:`frequency_response`: (state weights on [zcw, vc, zwg, vw], feed-through
#: of zg): absolute positions include the road height itself
MOTION_OUTPUTS = {"zc": ((1.0, 0.0, 1.0, 0.0), 1.0), "zw": ((0.0, 0.0, 1.0, 0.0), 1.0),
                  "vc": ((0.0, 1.0, 0.0, 0.0), 0.0), "vw": ((0.0, 0.0, 0.0, 1.0), 0.0),
                  "vcw": ((0.0, 1.0, 0.0, -1.0), 0.0)}


@dataclass(frozen=True)
class StateSpace:
    """``x' = A x + B u``, ``y = C x`` with ``u = zg'`` [m/s]; rows of ``C`` follow :data:`OUTPUTS`.

    ``C`` rows: chassis acceleration ``zc''`` [m/s^2], dynamic tire load ``Fdyn = -cw (zw - zg)``
    [N], suspension deflection ``zcw`` [m]. ``D`` is zero for all three (no feed-through of ``zg'``).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    states: tuple[str, ...]


def state_space_from_gains(vehicle: Vehicle, gains: LinearGains) -> StateSpace:
    """State space of ``Fcw = -(kz zcw + kv vcw + kl zl + kc vc)`` on ``vehicle``."""
    cols = {f: np.array([getattr(gains, f)]) for f in GAIN_FIELDS}
    A, B, C = state_space_arrays(vehicle, cols, gains.uses_filter)
    return StateSpace(A[0], B[0][:, None], C[0], STATE_NAMES[:A.shape[1]])


STATE_NAMES = ("zcw", "vc", "zwg", "vw", "zl")


def state_space_arrays(vehicle: Vehicle, gains: dict[str, np.ndarray], uses_filter: bool
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`state_space_from_gains` for ``n`` points at once.

    Parameters
    ----------
    gains : dict
        :data:`suspsweep.physics.models.GAIN_FIELDS` -> float64[n] (:func:`suspsweep.physics.models.linear_gain_columns`).
    uses_filter : bool
        Keep the low-pass state ``zl`` (5 states; else 4).

    Returns
    -------
    A : float64[n, m, m]
        [1/s]
    B : float64[n, m]
        Input vectors for ``u = zg'``.
    C : float64[n, 3, m]
        Output rows ``zc''`` [m/s^2], ``Fdyn`` [N], ``zcw`` [m] (:data:`OUTPUTS`).
    """
    mc, mw, cw, dw, T = vehicle.mc, vehicle.mw, vehicle.cw, vehicle.dw, vehicle.T
    kz, kv, kl, kc = gains["kz"], gains["kv"], gains["kl"], gains["kc"]
    n = len(kz)
    A = np.zeros((n, 5, 5))
    A[:, 0, 1], A[:, 0, 3] = 1.0, -1.0
    A[:, 1, 0], A[:, 1, 1], A[:, 1, 3], A[:, 1, 4] = -kz / mc, -(kv + kc) / mc, kv / mc, -kl / mc
    A[:, 2, 3] = 1.0
    A[:, 3, 0], A[:, 3, 1], A[:, 3, 2], A[:, 3, 3], A[:, 3, 4] = kz / mw, (kv + kc) / mw, -cw / mw, -(kv + dw) / mw, kl / mw
    A[:, 4, 0], A[:, 4, 4] = 1.0 / T, -1.0 / T
    B = np.zeros((n, 5))
    B[:, 2], B[:, 3] = -1.0, dw / mw
    C = np.zeros((n, 3, 5))
    C[:, 0] = A[:, 1]
    C[:, 1, 2] = -cw
    C[:, 2, 0] = 1.0
    m = 5 if uses_filter else 4
    return (np.ascontiguousarray(A[:, :m, :m]), np.ascontiguousarray(B[:, :m]), np.ascontiguousarray(C[:, :, :m]))


def _gains(vehicle: Vehicle, kind: str, params: dict | None) -> LinearGains:
    if kind not in LINEAR_KINDS:
        raise ModelError(f"model {kind!r} is not linear; linear models: {', '.join(LINEAR_KINDS)}")
    g = linear_gains(vehicle, kind, params or {})
    if g is None:
        raise ModelError(f"model {kind!r} with a force limit F_max is not linear")
    return g


def state_space(vehicle: Vehicle, kind: str, params: dict | None = None) -> StateSpace:
    """State space of a linear model (``passive``, ``standard``, ``type1``, ``type2``, ``skyhook_active``).

    Parameters
    ----------
    vehicle : Vehicle
        The quarter car (SI units).
    kind : str
        Model kind (:data:`suspsweep.physics.models.LINEAR_KINDS`).
    params : dict, optional
        Model parameters (frequencies [Hz], ratios [-], coefficients [N s/m]); left out ones take
        the passive values.

    Returns
    -------
    StateSpace
        ``A`` [1/s], ``B``, ``C`` for the outputs ``zc''`` [m/s^2], ``Fdyn`` [N], ``zcw`` [m],
        driven by ``zg'`` [m/s]; 5 states for Type 1/2, 4 otherwise.

    Raises
    ------
    ModelError
        An unknown or nonlinear kind, or a parameter the kind does not take.
    """
    return state_space_from_gains(vehicle, _gains(vehicle, kind, params))


def eigenvalues(vehicle: Vehicle, kind: str, params: dict | None = None) -> np.ndarray:
    """Eigenvalues [1/s] of a linear model, sorted by decreasing modulus.

    Parameters
    ----------
    vehicle, kind, params
        As for :func:`state_space`.

    Returns
    -------
    numpy.ndarray
        Complex eigenvalues [1/s]: wheel-hop pair first, then the body pair (and the filter).

    References
    ----------
    .. [1] Pletschen, Spirk, Lohmann, first paper, Sect. 2.1 (the car: mc 500 kg, mw 70 kg).

    Examples
    --------
    >>> from suspsweep.physics.vehicle import Vehicle
    >>> np.round(eigenvalues(Vehicle(), "passive"), 2)
    array([-10.6 +61.26j, -10.6 -61.26j,  -1.22 +6.53j,  -1.22 -6.53j])
    """
    ev = np.linalg.eigvals(state_space(vehicle, kind, params).A)
    return ev[np.argsort(-np.abs(ev), kind="stable")]


#: an eigenvalue counts as decaying only when ``Re ev < -STABILITY_RTOL |ev|``: an undamped mode's
#: real part is rounding noise of either sign (+-4e-15 1/s), and must not decide the status
STABILITY_RTOL = 1e-9


def eigenvalues_stable(ev) -> bool:
    """Asymptotic stability of a set of eigenvalues [1/s]; marginal ones (undamped modes, to within
    :data:`STABILITY_RTOL` of their size) count as not stable."""
    ev = np.asarray(ev)
    return bool(np.all(ev.real < -STABILITY_RTOL * np.abs(ev)))


def is_stable(ss: StateSpace) -> bool:
    """Whether every mode of ``ss`` decays (marginal modes do not: no stationary rms exists)."""
    return eigenvalues_stable(np.linalg.eigvals(ss.A))


def modal_frequency_damping(ev: complex) -> tuple[float, float]:
    """Natural frequency [Hz] and damping ratio [-] of one eigenvalue."""
    wn = abs(ev)
    return wn / (2 * math.pi), (-ev.real / wn if wn > 0 else 1.0)


# --- exact stationary rms --------------------------------------------------------------------

def _augmented_with_weighting(ss: StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quarter car + ISO 2631 Wk on ``zc''``: returns ``A, B`` and ``C`` with rows
    ``zc_acc, zc_iso, fdyn, zcw``."""
    Aw, Bw, Cw, Dw = iso2631.analog_state_space("Wk")
    n, m = ss.A.shape[0], Aw.shape[0]
    c_acc = ss.C[0:1]
    A = np.block([[ss.A, np.zeros((n, m))], [Bw @ c_acc, Aw]])
    B = np.vstack([ss.B, np.zeros((m, 1))])
    C = np.vstack([
        np.hstack([c_acc, np.zeros((1, m))]),
        np.hstack([Dw @ c_acc, Cw]),
        np.hstack([ss.C[1:3], np.zeros((2, m))]),
    ])
    return A, B, C


#: the rms values of the exact path (the metrics table's ``exact`` rms rows, in its order), the row
#: order of :func:`_rms_outputs`, :func:`_stationary_rms_batch` and :func:`rk4_stationary_rms`
RMS_KEYS = EXACT_RMS


def _rms_outputs(ss: StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quarter car + Wk with output rows for :data:`RMS_KEYS` (velocities: vc, vw, vc - vw)."""
    A, B, C = _augmented_with_weighting(ss)
    vel = np.zeros((3, A.shape[0]))
    vel[0, 1], vel[1, 3], vel[2, 1], vel[2, 3] = 1.0, 1.0, 1.0, -1.0
    return A, B, np.vstack([C, vel])


def stationary_rms(vehicle: Vehicle, kind: str, params: dict | None, q: float) -> dict[str, float]:
    """Exact stationary rms on a white road velocity of two-sided intensity ``q`` [m^2/s].

    Solves ``A P + P A^T + q B B^T = 0`` for the quarter car with the ISO 2631-1 Wk filter on
    ``zc''`` (:func:`scipy.linalg.solve_continuous_lyapunov`); ``rms = sqrt(C P C^T)``.

    Parameters
    ----------
    vehicle, kind, params
        As for :func:`state_space`.
    q : float
        Two-sided intensity of ``zg'`` [m^2/s] (:func:`suspsweep.physics.roads.white_velocity_intensity`).

    Returns
    -------
    dict
        ``zc_acc_rms`` [m/s^2], ``zc_iso_rms`` [m/s^2], ``fdyn_rms`` [N], ``zcw_rms`` [m],
        ``vc_rms``, ``vw_rms``, ``vcw_rms`` [m/s] (body, wheel and damper velocity); all NaN
        when the model is unstable.

    Examples
    --------
    >>> from suspsweep import roads
    >>> from suspsweep.physics.vehicle import Vehicle
    >>> q = roads.white_velocity_intensity(roads.iso8608_gd("B"), 50.0)   # class B, 180 km/h
    >>> rms = stationary_rms(Vehicle(), "standard", {"fc": 1.2, "Dc": 0.3}, q)
    >>> round(rms["fdyn_rms"]), round(rms["zc_iso_rms"], 3)
    (876, 0.841)
    """
    ss = state_space(vehicle, kind, params)
    if not is_stable(ss):
        return dict.fromkeys(RMS_KEYS, math.nan)
    A, B, C = _rms_outputs(ss)
    from scipy import linalg

    P = linalg.solve_continuous_lyapunov(A, -q * (B @ B.T))
    var = np.einsum("ij,jk,ik->i", C, P, C)
    return {k: float(math.sqrt(max(v, 0.0))) for k, v in zip(RMS_KEYS, var)}


def wk_modal() -> tuple:
    """The analogue Wk filter in its eigenbasis, computed once per process: ``(lw, Vw, Vw^-1, Bw,
    Cw, Dw)`` with ``Aw = Vw diag(lw) Vw^-1`` (what :func:`stationary_rms_batch` needs of it)."""
    global _WK_MODAL
    if _WK_MODAL is None:
        Aw, Bw, Cw, Dw = iso2631.analog_state_space("Wk")
        lw, Vw = np.linalg.eig(Aw)
        _WK_MODAL = (lw, Vw, np.linalg.inv(Vw), Bw[:, 0], Cw[0], float(Dw[0, 0]))
    return _WK_MODAL


_WK_MODAL = None


def stationary_rms_batch(A: np.ndarray, B: np.ndarray, C: np.ndarray, q: float,
                         wk: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Exact stationary rms of many quarter cars with the Wk filter at once.

    The augmented system is block lower triangular, ``[[Ac, 0], [Bw c_acc, Aw]]`` with ``Aw``
    fixed, so the Lyapunov equation splits into a car block, a Sylvester equation coupling car and
    filter and a filter block; in the eigenbases of ``Ac`` (per point) and ``Aw`` (once) each is an
    elementwise division. The results equal :func:`stationary_rms` (Bartels-Stewart, scipy) to about
    1e-12 (tested to 1e-9); points whose eigenvectors are badly conditioned (near-repeated
    eigenvalues) are flagged for the caller to solve with :func:`stationary_rms`.

    Parameters
    ----------
    A : float64[N, m, m]
        Car state matrices (:func:`state_space`, same ``m`` for all) [1/s].
    B : float64[N, m]
        Input vectors for ``u = zg'``.
    C : float64[N, 3, m]
        Car output rows ``zc''``, ``Fdyn``, ``zcw`` (:attr:`StateSpace.C`).
    q : float
        Two-sided intensity of the white road velocity [m^2/s].
    wk : tuple, optional
        :func:`wk_modal` (computed here when left out).

    Returns
    -------
    rms : float64[N, 7]
        :data:`RMS_KEYS` in order; NaN where a point is not stable.
    fallback : bool[N]
        Stable points this method cannot solve reliably (solve them one by one).
    """
    filt = _filter_constants(*(wk if wk is not None else wk_modal()))
    rms = np.empty((A.shape[0], len(RMS_KEYS)))
    fallback = np.empty(A.shape[0], dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):  # unstable points divide by ~0: masked below
        for lo in range(0, A.shape[0], EXACT_BLOCK):
            sl = slice(lo, lo + EXACT_BLOCK)
            rms[sl], fallback[sl] = _stationary_rms_batch(A[sl], B[sl], C[sl], q, *filt)
    return rms, fallback


def _filter_constants(lw, Vw, Vwi, bw, cw, dw):
    """What :func:`_stationary_rms_batch` needs of the Wk filter, once per call:
    ``(lw, Vw, u, k, cw, dw)`` with ``u = Vw^-1 bw`` and ``k = Re(Vw^-T mvec)``,
    ``mvec_b = sum_a s_a u_a s_b / (lw_a + lw_b)``, ``s = Vw^T cw`` (derivation there)."""
    u = Vwi @ bw
    s_w = Vw.T @ cw
    k_w = (Vwi.T @ ((s_w * u)[:, None] * s_w[None, :] / (lw[:, None] + lw[None, :])).sum(axis=0)).real
    return lw, Vw, u, k_w, cw, dw


#: Points solved together by :func:`stationary_rms_batch`: a block's temporaries (a few hundred kB)
#: stay in a core's cache. Chunks of 6250 points did not scale on two threads at all (0.95x, the
#: two-thread ceiling 1.97x); blocks of 1000 reached 1.85x against 1.88x (AMD EPYC, in one
#: process). Each point is solved on its own, so the block size does not change a bit.
EXACT_BLOCK = 1024


#: eigenvector matrices of the car at least this ill-conditioned go to the one-by-one solve
COND_MAX = 1e7


def _stationary_rms_batch(A, B, C, q, lw, Vw, u, k_w, cw, dw):
    n_pts, m = A.shape[0], A.shape[1]
    lc, Vc = np.linalg.eig(A)                                  # (N, m), (N, m, m)
    stable = np.all(lc.real < -STABILITY_RTOL * np.abs(lc), axis=1)
    usable = stable
    try:
        Vci = np.linalg.inv(np.where(usable[:, None, None], Vc, np.eye(m)))
    except np.linalg.LinAlgError:  # an exactly singular eigenvector matrix: find it by an SVD
        cond2 = np.linalg.cond(Vc)
        usable = stable & np.isfinite(cond2) & (cond2 < COND_MAX)
        Vci = np.linalg.inv(np.where(usable[:, None, None], Vc, np.eye(m)))
    # ||Vc||_F ||Vc^-1||_F bounds the 2-norm condition number from above (within a factor m), from
    # the inverse the solve needs anyway: a fifth of the cost of an SVD per point
    cond = np.linalg.norm(Vc, axis=(1, 2)) * np.linalg.norm(Vci, axis=(1, 2))
    ok = usable & np.isfinite(cond) & (cond < COND_MAX)
    # car block: Ac P11 + P11 Ac^T + q b b^T = 0
    bt = np.einsum("nij,nj->ni", Vci, B)
    P11t = -q * bt[:, :, None] * bt.conj()[:, None, :] / (lc[:, :, None] + lc.conj()[:, None, :])
    P11 = (Vc @ P11t @ Vc.conj().transpose(0, 2, 1)).real
    c_acc = C[:, 0, :]                                          # (N, m)
    # The filter is driven by zc'' alone (G = bw c_acc has rank one), and of P21 and P22 only
    # h = P21 c_acc^T and cw P22 cw^T are needed. In the eigenbases both collapse to sums:
    # coupling Aw P21 + P21 Ac^T + G P11 = 0 gives, with u = Vw^-1 bw, v = Vc^-1 P11 c_acc^T and
    # r = Vc^T c_acc^T, h = Re(Vw y), y_a = -u_a sum_j v_j r_j / (lw_a + lc_j);
    # filter block Aw P22 + P22 Aw^T + (G P21^T + P21 G^T) = 0 gives cw P22 cw^T = -2 Re(k) . h
    # with the constant k = Vw^-T mvec, mvec_b = sum_a s_a u_a s_b / (lw_a + lw_b), s = Vw^T cw
    # (u and k: _filter_constants).
    g = np.einsum("nj,njk->nk", c_acc, P11)                     # P11 c_acc^T (P11 symmetric)
    z = np.einsum("njk,nk->nj", Vci, g) * np.einsum("nij,ni->nj", Vc, c_acc)   # v_j r_j
    y = -u[None, :] * (z[:, None, :] / (lw[None, :, None] + lc[:, None, :])).sum(axis=2)
    # einsum, not "@": a BLAS matrix-vector product may sum in an order that depends on the number
    # of rows, and a point's numbers must not depend on which points share its batch
    h = np.einsum("na,ka->nk", y, Vw).real                      # (N, 8)
    quad = lambda c: np.einsum("ni,nij,nj->n", c, P11, c)
    var = np.empty((n_pts, 7))
    var[:, 0] = quad(c_acc)
    var[:, 1] = dw * dw * var[:, 0] + 2.0 * dw * np.einsum("nk,k->n", h, cw) - 2.0 * np.einsum("nk,k->n", h, k_w)
    var[:, 2] = quad(C[:, 1, :])
    var[:, 3] = quad(C[:, 2, :])
    vel = np.zeros((3, m))
    vel[0, 1], vel[1, 3], vel[2, 1], vel[2, 3] = 1.0, 1.0, 1.0, -1.0
    for i in range(3):
        var[:, 4 + i] = quad(np.broadcast_to(vel[i], (n_pts, m)))
    rms = np.sqrt(np.maximum(var, 0.0))
    rms[~ok] = np.nan
    return rms, stable & ~ok


def rms_relative_std(vehicle: Vehicle, kind: str, params: dict | None, q: float,
                     duration: float, f_max: float = 200.0) -> dict[str, float]:
    """Relative standard deviation of an rms estimated over ``duration`` [s] of one realisation.

    For a Gaussian stationary signal with two-sided PSD ``S(f)`` the time-averaged square over
    ``T`` has variance ``(2/T) int S(f)^2 df`` (long-record approximation); the rms's relative
    spread is half the relative spread of the mean square. This is the tolerance that the run
    length justifies when RK4 is compared with the exact values.
    """
    ss = state_space(vehicle, kind, params)
    A, B, C = _rms_outputs(ss)
    f = np.linspace(0.0, f_max, 40001)
    n = A.shape[0]
    h = np.array([(C @ np.linalg.solve(2j * math.pi * fk * np.eye(n) - A, B))[:, 0] for fk in f])
    S = q * np.abs(h) ** 2                          # two-sided PSD per Hz, f >= 0 half
    from scipy import integrate

    var = 2.0 * integrate.trapezoid(S, f, axis=0)
    var_of_ms = 2.0 / duration * 2.0 * integrate.trapezoid(S ** 2, f, axis=0)
    return {k: float(0.5 * math.sqrt(vm) / v) for k, v, vm in zip(RMS_KEYS, var, var_of_ms)}


# --- frequency responses ---------------------------------------------------------------------

def frequency_response(vehicle: Vehicle, kind: str, params: dict | None, freq_hz,
                       output: str = "zc_acc") -> np.ndarray:
    """Complex frequency response from road height ``zg`` to ``output`` at ``freq_hz`` [Hz].

    ``output``: ``"zc_acc"`` [(m/s^2)/m], ``"fdyn"`` [N/m], ``"zcw"`` [m/m]; body and wheel
    position ``"zc"``, ``"zw"`` [m/m] and velocity ``"vc"``, ``"vw"``, damper velocity ``"vcw"``
    [(m/s)/m]. The state space is driven by ``zg'``, so ``H_zg = s H_zg' (+ 1 for the absolute
    positions, which contain ``zg`` itself)``.

    Parameters
    ----------
    vehicle, kind, params
        As for :func:`state_space`.
    freq_hz : float or array_like
        Frequencies [Hz].
    output : {"zc_acc", "fdyn", "zcw"}
        The response.

    Returns
    -------
    numpy.ndarray
        Complex responses, one per frequency.

    Examples
    --------
    >>> from suspsweep.physics.vehicle import Vehicle
    >>> np.abs(frequency_response(Vehicle(), "passive", {}, [1.0, 10.0], "fdyn")).round(-3)
    array([ 61000., 730000.])
    """
    return frequency_responses(vehicle, kind, params, freq_hz, (output,))[output]


def frequency_responses(vehicle: Vehicle, kind: str, params: dict | None, freq_hz, outputs) -> dict[str, np.ndarray]:
    """:func:`frequency_response` of several ``outputs`` from one solve (the solve is the cost;
    the outputs only project its result): output name -> complex responses, one per frequency."""
    for output in outputs:
        if output not in OUTPUTS and output not in MOTION_OUTPUTS:
            raise SuspsweepError(f"unknown output {output!r}; known: {', '.join(OUTPUTS + tuple(MOTION_OUTPUTS))}")
    ss = state_space(vehicle, kind, params)
    n = ss.A.shape[0]
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    s = 2j * math.pi * f
    # one batched solve of (s I - A) x = B over every frequency (a loop of solves cost 0.1 ms each)
    x = np.linalg.solve(s[:, None, None] * np.eye(n) - ss.A, np.broadcast_to(ss.B[:, :1], (f.size, n, 1)))[:, :, 0]
    out = {}
    for output in outputs:
        if output in OUTPUTS:
            c, feed = ss.C[OUTPUTS.index(output)], 0.0
        else:
            weights, feed = MOTION_OUTPUTS[output]
            c = np.zeros(n)
            c[:4] = weights
        # the projection one frequency at a time: a matrix product sums in another order (last bits)
        out[output] = s * np.array([c @ xk for xk in x]) + feed
    return out


def complex_stiffness(vehicle: Vehicle, kind: str, params: dict | None, freq_hz: float) -> complex:
    """``-Fcw(jw)/Zcw(jw)`` [N/m] of a reference model's force law; real part = stiffness,
    imaginary part / w = damping (first paper, eq. 14)."""
    g = _gains(vehicle, kind, params)
    s = 2j * math.pi * freq_hz
    hlp = 1.0 / (1.0 + vehicle.T * s)
    return g.kz + g.kv * s + g.kl * hlp


# --- RK4 stability -----------------------------------------------------------------------------

#: radius of the largest half-disk centred at 0 inside RK4's stability region (the boundary comes
#: closest, 2.6156, at about 123 degrees); |lambda| dt below it needs no closer look
RK4_DISK_RADIUS = 2.6155


def _rk4_amplification(z):
    return np.abs(1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24)


def rk4_max_dt(ev: complex) -> float:
    """Largest step [s] for which classic RK4 is stable on ``x' = ev x`` (``Re ev < 0``)."""
    if ev == 0:
        return math.inf
    h_hi = 3.0 / abs(ev)
    grid = np.linspace(0.0, h_hi, 3001)[1:]
    bad = np.nonzero(_rk4_amplification(grid * ev) > 1.0 + 1e-12)[0]
    if bad.size == 0:
        return float(h_hi)
    lo = grid[bad[0] - 1] if bad[0] > 0 else 0.0
    hi = grid[bad[0]]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _rk4_amplification(mid * ev) > 1.0 + 1e-12:
            hi = mid
        else:
            lo = mid
    return float(lo)


@dataclass(frozen=True)
class StepLimit:
    """The stiffest mode of a model and the largest stable RK4 step for it."""

    dt_max: float
    eigenvalue: complex
    mode: str

    def describe(self) -> str:
        f, zeta = modal_frequency_damping(self.eigenvalue)
        return (f"{self.mode} mode (eigenvalue {self.eigenvalue.real:.4g}{self.eigenvalue.imag:+.4g}j 1/s, "
                f"{f:.3g} Hz, damping {zeta:.3g}) is stable with RK4 only for dt <= {self.dt_max:.4g} s")


def _mode_name(ss: StateSpace, vec: np.ndarray) -> str:
    # participation of absolute chassis zc = zcw + zwg + zg and wheel zw = zwg + zg (zg = 0 for modes)
    zc, zw = abs(vec[0] + vec[2]), abs(vec[2])
    if ss.A.shape[0] == 5 and abs(vec[4]) > max(zc, zw, abs(vec[0])):
        return "filter"
    return "wheel-hop" if zw > zc else "body"


def step_limit_of(ss: StateSpace) -> StepLimit:
    ev, vecs = np.linalg.eig(ss.A)
    best = None
    for i, e in enumerate(ev):
        if e.real >= 0:
            continue
        h = rk4_max_dt(complex(e))
        if best is None or h < best.dt_max:
            best = StepLimit(h, complex(e), _mode_name(ss, vecs[:, i]))
    return best if best is not None else StepLimit(math.inf, 0j, "none")


def bounding_systems(vehicle: Vehicle, kind: str, params: dict | None = None) -> list[StateSpace]:
    """The linear system of a linear model, or the linear systems a switching law moves between
    (:func:`suspsweep.physics.models.damper_extremes`)."""
    if kind in LINEAR_KINDS and (gains := linear_gains(vehicle, kind, params or {})) is not None:
        if vehicle.damper_asymmetry != 1.0 and kind in REFERENCE_MODELS:
            # an asymmetric damper: the law in tension and in compression (damper_sides)
            return [state_space_from_gains(vehicle, g) for g in damper_sides(vehicle, kind, gains)]
        return [state_space(vehicle, kind, params)]
    return [state_space_from_gains(vehicle, g) for g in damper_extremes(vehicle, kind, params or {})]


def step_limit(vehicle: Vehicle, kind: str, params: dict | None = None) -> StepLimit:
    """Stiffest mode and largest stable RK4 step [s] of a model; switching laws are bounded by
    the linear systems they switch between (:func:`suspsweep.physics.models.damper_extremes`).

    Examples
    --------
    >>> from suspsweep.physics.vehicle import Vehicle
    >>> lim = step_limit(Vehicle(), "standard")
    >>> lim.mode, round(lim.dt_max, 4)
    ('wheel-hop', 0.0475)
    """
    return min((step_limit_of(ss) for ss in bounding_systems(vehicle, kind, params)), key=lambda s: s.dt_max)


def bounding_eigenvalues(vehicle: Vehicle, kind: str, p: dict[str, np.ndarray], n: int
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues [1/s] of the bounding systems (:func:`bounding_systems`) of ``n`` points of one
    kind at once (resolved columns ``p``).

    Returns
    -------
    ev : complex128[n, k]
        All eigenvalues of every point's bounding systems (a linear point's system repeated).
    linear_model : bool[n]
        Points that are linear models (their stability decides whether they are simulated).
    """
    if kind == "skyhook_active":
        linear_model = np.isinf(p["F_max"])
    else:
        linear_model = np.full(n, kind in LINEAR_KINDS)
    if linear_model.all():
        g = linear_gain_columns(vehicle, kind, p, n)
        ev = [np.linalg.eigvals(state_space_arrays(vehicle, side, REGISTRY[kind].frequency_selective)[0])
              for side in damper_side_columns(vehicle, kind, g)]
        # an asymmetric damper's two sides: every mode of both must decay, the stiffer sets the step
        return (ev[0] if len(ev) == 1 else np.concatenate(ev, axis=1)), linear_model
    first, second, third = damper_extreme_columns(vehicle, kind, p, n)
    # the linear skyhook points of a mixed batch have the skyhook law as their one system
    first = {**first, "kc": np.where(linear_model, p["Ba"], 0.0)}
    ev = [np.linalg.eigvals(state_space_arrays(vehicle, g, False)[0]) for g in (first, second, third)]
    return np.concatenate(ev, axis=1), linear_model


# --- RK4 accuracy ------------------------------------------------------------------------------
# Stability is not enough: at 0.999 of the stability limit RK4 is stable and its rms values are
# several times the exact ones. The step check bounds the error of every mode instead
# (docs/model.md section 6): a mode of eigenvalue lambda is taken as a damped oscillator with
# natural frequency |lambda| and damping ratio -Re(lambda)/|lambda| (a real eigenvalue: the
# critically damped oscillator with that double root), driven by white noise held over each step
# as the kernel's white road velocity is; RK4's stationary rms of its position and velocity, with
# the noise entering either equation, is compared with the exact one. The Wk-weighted acceleration
# adds the bilinear biquads' gain error at the mode's frequency.

#: the accuracy the step check guarantees: every mode's rms within this fraction of exact
RK4_RMS_TOL = 0.01
#: modes with ``|lambda| dt <= SCREEN_Y`` and damping ratio ``>= SCREEN_ZETA`` are within 0.5 % of
#: exact (``test_accuracy_screen_lies_inside_the_tolerance``): no closer look needed
SCREEN_Y, SCREEN_ZETA = 0.1, 1e-4
#: ``|lambda| dt`` up to which :func:`oscillator_rms_error` grows with the step (tested)
Y_MAX = 1.0


def oscillator_rms_error(zeta, y) -> np.ndarray:
    """Largest relative error of RK4's stationary rms on a white-noise-driven damped oscillator.

    ``x'' + 2 zeta w x' + w^2 x = noise`` (and the noise in ``x'`` instead), unit ``w``, step
    ``y = w dt``, the noise held over each step with variance ``q/dt``; the stationary covariance
    of the RK4 recursion ``x_k+1 = R(yA) x_k + dt S(yA) b u_k`` (discrete Lyapunov equation) against
    the exact ``A P + P A^T + q b b^T = 0``, worst of the rms of ``x`` and ``x'``. ``inf`` where
    RK4 is unstable, for ``y > Y_MAX`` and for ``zeta = 0`` (no stationary rms). Arrays that
    broadcast, ``zeta`` in [0, 1].
    """
    zeta, y = np.broadcast_arrays(np.asarray(zeta, dtype=float), np.asarray(y, dtype=float))
    shape = zeta.shape
    zeta_all, y_all = zeta.ravel(), y.ravel()
    out = np.where(y_all == 0, 0.0, math.inf)
    # beyond Y_MAX the errors of single outputs can cancel by accident (0.07 % at y = 2, zeta
    # 0.5): no bound there, and every limit lies below it anyway
    use = (y_all > 0) & (y_all <= Y_MAX) & (zeta_all > 0)
    zeta, y = zeta_all[use], y_all[use]
    k = zeta.size
    A = np.zeros((k, 2, 2))
    A[:, 0, 1], A[:, 1, 0], A[:, 1, 1] = 1.0, -1.0, -2.0 * zeta
    eye2, eye4 = np.eye(2), np.eye(4)
    Z = y[:, None, None] * A
    Z2 = Z @ Z
    Z3 = Z2 @ Z
    R = eye2 + Z + Z2 / 2 + Z3 / 6 + Z3 @ Z / 24
    S = eye2 + Z / 2 + Z2 / 6 + Z3 / 24
    kron = lambda X, Y: np.einsum("nij,nkl->nikjl", X, Y).reshape(k, 4, 4)
    eye_k = np.broadcast_to(eye2, (k, 2, 2))
    lyap = kron(eye_k, A) + kron(A, eye_k)
    stein = eye4 - kron(R, R)
    worst = np.zeros(k)
    h = y
    with np.errstate(all="ignore"):
        for b in (np.array([0.0, 1.0]), np.array([1.0, 0.0])):
            P = np.linalg.solve(lyap, np.broadcast_to(-np.outer(b, b).ravel(), (k, 4))[..., None])[..., 0]
            G = np.einsum("nij,j->ni", S, b) * y[:, None]
            Pd = np.linalg.solve(stein, (np.einsum("ni,nj->nij", G, G).reshape(k, 4) / h[:, None])[..., None])[..., 0]
            for i in (0, 3):
                worst = np.maximum(worst, np.abs(np.sqrt(np.abs(Pd[:, i] / P[:, i])) - 1.0))
    unstable = np.max(np.abs(np.linalg.eigvals(R)), axis=1) >= 1.0
    worst[unstable | ~np.isfinite(worst)] = math.inf
    out[use] = worst
    return out.reshape(shape)


def wk_gain_error(f_hz, dt: float) -> np.ndarray:
    """Relative gain error of the kernel's digital Wk biquads (bilinear transform at step ``dt``
    [s]) against the analogue weighting at ``f_hz`` [Hz]: the bilinear transform's response at
    ``f`` is the analogue one at ``tan(pi f dt)/(pi dt)``. ``inf`` at or beyond Nyquist; 0 where
    the weighting is 0 (``f = 0``)."""
    f = np.asarray(f_hz, dtype=float)
    if dt <= 0:
        return np.zeros(f.shape)
    below = f < 0.5 / dt
    warped = np.tan(math.pi * np.where(below, f, 0.0) * dt) / (math.pi * dt)
    gain = iso2631.weighting_gain(f)
    with np.errstate(all="ignore"):
        err = np.where(gain > 0, np.abs(iso2631.weighting_gain(warped) / gain - 1.0), 0.0)
    return np.where(below, err, math.inf)


def mode_rms_error(ev, dt: float) -> np.ndarray:
    """Bound of the relative rms error RK4 at step ``dt`` [s] gives a mode of eigenvalue ``ev``
    [1/s] (array): :func:`oscillator_rms_error` plus :func:`wk_gain_error` at ``|ev|/(2 pi)``.
    A mode that does not decay (an undamped mode of a switching law's bounding system) has no
    stationary rms: only RK4's stability counts (0 inside :data:`RK4_DISK_RADIUS`, else inf)."""
    ev = np.asarray(ev, dtype=complex)
    w = np.abs(ev)
    y = w * dt
    decaying = ev.real < -STABILITY_RTOL * w
    out = np.where(y <= RK4_DISK_RADIUS, 0.0, math.inf)
    if decaying.any():
        zeta = np.clip(-ev.real[decaying] / w[decaying], 0.0, 1.0)
        out[decaying] = (oscillator_rms_error(zeta, y[decaying])
                         + wk_gain_error(w[decaying] / (2 * math.pi), dt))
    return out


def accurate_dt(ev: complex) -> float:
    """Largest step [s] at which :func:`mode_rms_error` of ``ev`` [1/s] stays within
    :data:`RK4_RMS_TOL` (bisection; the error grows with ``dt`` up to ``|ev| dt = 1``, tested)."""
    w = abs(ev)
    if w == 0:
        return math.inf
    decaying = ev.real < -STABILITY_RTOL * w
    if not decaying:
        return RK4_DISK_RADIUS / w
    lo, hi = 0.0, 1.0 / w
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if mode_rms_error(np.array([ev]), mid)[0] > RK4_RMS_TOL:
            hi = mid
        else:
            lo = mid
    return lo


@dataclass(frozen=True)
class StepError:
    """The mode of a point that RK4 at step ``dt`` integrates least accurately."""

    dt: float
    eigenvalue: complex
    mode: str
    error: float      # bound of the relative rms error at dt (inf: RK4 unstable)
    dt_ok: float      # the largest step within RK4_RMS_TOL for this mode [s]

    def describe(self) -> str:
        f, zeta = modal_frequency_damping(self.eigenvalue)
        z = self.dt * self.eigenvalue
        if math.isfinite(self.error):
            what = f"gets ~{100 * self.error:.2g} % rms error from RK4 at this step"
        elif _rk4_amplification(z) > 1.0 + 1e-12:
            what = "is unstable with RK4 at this step"
        else:
            what = f"is far outside RK4's accurate range at this step (|lambda| dt = {abs(z):.3g})"
        return (f"{self.mode} mode ({f:.3g} Hz, damping {zeta:.3g}) {what}; use dt <= {self.dt_ok:.3g} s "
                f"(rms within {100 * RK4_RMS_TOL:g} % of exact, docs/model.md section 6)")


def _step_error_of(ss: StateSpace, dt: float) -> StepError | None:
    ev, vecs = np.linalg.eig(ss.A)
    err = mode_rms_error(ev, dt)
    i = int(np.argmax(err))
    if not err[i] > RK4_RMS_TOL:
        return None
    return StepError(dt, complex(ev[i]), _mode_name(ss, vecs[:, i]), float(err[i]), accurate_dt(complex(ev[i])))


def bounding_systems_stable(ev: np.ndarray, linear_model: np.ndarray) -> np.ndarray:
    """Stability (bool[n]) from :func:`bounding_eigenvalues`: a linear model when every mode
    decays; a switching law when at least one of its bounding systems decays in every mode. A
    switching law's force lies between its bounding systems'; when none of them damps every mode
    (in practice: no damping anywhere, ``Bp = Ba = 0`` on an undamped tire, where the law is the
    undamped spring), it has no stationary state, as the same passive car has none."""
    n = ev.shape[0]
    # a switching law's three 4-state systems, or a linear model's one system (or its damper's two sides)
    m = ev.shape[1] if linear_model.all() else 4 if ev.shape[1] > 5 else ev.shape[1]
    decays = (ev.real < -STABILITY_RTOL * np.abs(ev)).reshape(n, -1, m)
    per_system = np.all(decays, axis=2)
    return np.where(linear_model, np.all(per_system, axis=1), np.any(per_system, axis=1))


#: a run has settled when starting from rest takes at most this off the slowest mode's expected
#: mean square (10 %: 5 % off its rms); the shipped configs' worst point is at 0.1 %, the lightly
#: damped points the issue found at 40-99 %
SETTLE_TOL = 0.1


def decay_times(vehicle: Vehicle, kind: str, p: dict[str, np.ndarray], n: int) -> np.ndarray:
    """Decay time ``1/|Re lambda|`` [s] of the slowest mode of ``n`` points of one kind (resolved
    columns ``p``); a switching law's from its most damped bounding system (the law is taken to
    settle no faster than that); inf for a mode that does not decay."""
    ev, linear_model = bounding_eigenvalues(vehicle, kind, p, n)
    m = ev.shape[1] if linear_model.all() else 4 if ev.shape[1] > 5 else ev.shape[1]  # modes per system
    rate = np.maximum(-ev.real, 0.0).reshape(n, -1, m).min(axis=2)     # slowest mode per system
    rate = np.where(linear_model, rate.min(axis=1), rate.max(axis=1))
    with np.errstate(divide="ignore"):
        return 1.0 / rate


def start_bias(tau, t_settle: float, duration: float) -> np.ndarray:
    """Relative shortfall of a mean square over ``[t_settle, duration]`` [s] of a white-noise-driven
    mode with decay time ``tau`` [s] started from rest: its variance grows as
    ``1 - exp(-2 t/tau)``, so the average falls short by
    ``tau/(2 W) (exp(-2 t_settle/tau) - exp(-2 duration/tau))``, ``W = duration - t_settle``
    (-> 1 as ``tau`` -> inf)."""
    tau = np.asarray(tau, dtype=float)
    window = max(duration - t_settle, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bias = tau / (2 * window) * (np.exp(-2 * t_settle / tau) - np.exp(-2 * duration / tau))
    return np.where(np.isfinite(tau), bias, 1.0)


def settled_columns(vehicle: Vehicle, kind: str, p: dict[str, np.ndarray], n: int, t_settle: float,
                    duration: float) -> np.ndarray:
    """Whether each of ``n`` points has settled in an RK4 run of ``duration`` [s] measured after
    ``t_settle`` [s]: :func:`start_bias` of its slowest mode within :data:`SETTLE_TOL`."""
    return start_bias(decay_times(vehicle, kind, p, n), t_settle, duration) <= SETTLE_TOL


def step_check_columns(vehicle: Vehicle, kind: str, p: dict[str, np.ndarray], n: int, dt: float
                  ) -> tuple[np.ndarray, int | None, StepError | None]:
    """:func:`check_point` for ``n`` points of one kind at once.

    Returns ``(stable, first, limit)``: ``stable`` bool[n]; ``first`` the index of the first point
    whose ``dt`` [s] RK4 integrates less accurately than :data:`RK4_RMS_TOL` (None when there is
    none) and ``limit`` its :class:`StepError`. Eigenvalues are computed for the whole batch; the
    error bound is evaluated only for the modes outside :data:`SCREEN_Y`, :data:`SCREEN_ZETA`.
    """
    ev, linear_model = bounding_eigenvalues(vehicle, kind, p, n)
    stable = bounding_systems_stable(ev, linear_model)
    w = np.abs(ev)
    y = w * dt
    mode_decays = ev.real < -STABILITY_RTOL * w
    with np.errstate(invalid="ignore", divide="ignore"):
        screened = np.where(mode_decays, (y <= SCREEN_Y) & (-ev.real >= SCREEN_ZETA * w), y <= RK4_DISK_RADIUS)
    look = stable[:, None] & ~screened
    bad = np.zeros(n, dtype=bool)
    if look.any():
        err = np.zeros(ev.shape)
        err[look] = mode_rms_error(ev[look], dt)
        bad = np.any(err > RK4_RMS_TOL, axis=1)
    for i in np.nonzero(bad)[0]:
        params = {k: float(v[i]) for k, v in p.items()}
        _, limit = check_point(vehicle, kind, params, dt)
        if limit is not None:
            return stable, int(i), limit
    return stable, None, None


def check_point(vehicle: Vehicle, kind: str, params: dict | None, dt: float) -> tuple[bool, StepError | None]:
    """``(stable, limit)`` for one point at step ``dt`` [s].

    ``stable`` is False for a linear model with an eigenvalue in the closed right half plane, and
    for a switching law none of whose bounding systems decays (:func:`bounding_systems_stable`).
    ``limit`` is None when RK4 at ``dt`` keeps every mode of the point (of each bounding system,
    for a switching law) within :data:`RK4_RMS_TOL` of its exact rms (:func:`mode_rms_error`),
    else the :class:`StepError` of the worst mode.
    """
    systems = bounding_systems(vehicle, kind, params)
    linear_model = kind in LINEAR_KINDS and linear_gains(vehicle, kind, params or {}) is not None
    if not (all if linear_model else any)(is_stable(ss) for ss in systems):
        return False, None  # bounding_systems_stable
    worst = None
    for ss in systems:
        lim = _step_error_of(ss, dt)
        if lim is not None and (worst is None or lim.error > worst.error):
            worst = lim
    return True, worst


def rk4_stationary_rms(vehicle: Vehicle, kind: str, params: dict | None, q: float, dt: float) -> dict[str, float]:
    """The rms values an RK4 run at step ``dt`` [s] on a white road velocity of intensity ``q``
    [m^2/s] converges to over an infinitely long record (:data:`RMS_KEYS`): the kernel's
    recursion for a linear model, ``x_k+1 = R(dt A) x_k + dt S(dt A) B u_k`` with ``u_k`` held
    over the step (variance ``q/dt``), outputs sampled at ``t_k`` and ``zc''`` through the digital
    Wk biquads (:func:`suspsweep.physics.iso2631.digital_sos`), solved by the discrete Lyapunov equation.
    What :func:`stationary_rms` is to the exact path, without the run length's scatter: the
    reference that validates the step check (``RK4_RMS_TOL``)."""
    from scipy import linalg

    ss = state_space(vehicle, kind, params)
    n = ss.A.shape[0]
    Z = dt * ss.A
    Z2 = Z @ Z
    Z3 = Z2 @ Z
    eye = np.eye(n)
    R = eye + Z + Z2 / 2 + Z3 / 6 + Z3 @ Z / 24
    G = dt * (eye + Z / 2 + Z2 / 6 + Z3 / 24) @ ss.B[:, 0]
    Aw, Bw, Cw, Dw = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    for row in iso2631.digital_sos(dt):  # the biquads in series, as iso2631.analog_state_space
        a2, b2, c2, d2 = iso2631.section_state_space(row[:3], row[3:])
        k1, k2 = Aw.shape[0], a2.shape[0]
        Aw = np.block([[Aw, np.zeros((k1, k2))], [b2 @ Cw, a2]])
        Bw, Cw, Dw = np.vstack([Bw, b2 @ Dw]), np.hstack([d2 @ Cw, c2]), d2 @ Dw
    m = Aw.shape[0]
    c_acc = ss.C[0]
    F = np.block([[R, np.zeros((n, m))], [Bw @ c_acc[None, :], Aw]])
    g = np.concatenate([G, np.zeros(m)])
    P = linalg.solve_discrete_lyapunov(F, np.outer(g, g) * q / dt)
    vel = np.zeros((3, n))
    vel[0, 1], vel[1, 3], vel[2, 1], vel[2, 3] = 1.0, 1.0, 1.0, -1.0
    pad = lambda r: np.concatenate([r, np.zeros(m)])
    rows = [pad(c_acc), np.concatenate([Dw[0, 0] * c_acc, Cw[0]]), pad(ss.C[1]), pad(ss.C[2])] + [pad(r) for r in vel]
    return {k: float(math.sqrt(max(r @ P @ r, 0.0))) for k, r in zip(RMS_KEYS, rows)}
