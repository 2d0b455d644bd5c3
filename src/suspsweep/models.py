"""Suspension force laws (reference models and semi-active damper laws) as raw coefficients.

Pure numerics, no I/O. Every law produces the suspension force ``Fcw`` [N] on the chassis
(the wheel gets ``-Fcw``). The kernel works on the flat coefficient vectors built here, so the
physics of each law lives in exactly two places: the coefficient builders below and the
force evaluation in :mod:`suspsweep.kernel`.

Linear laws are written in one common form on the states ``zcw = zc - zw``, ``vcw = zcw'``,
``vc = zc'`` and the low-pass state ``zl = H_lp zcw`` (so ``vcw_low = zl' = (zcw - zl)/T``)::

    Fcw = -(kz*zcw + kv*vcw + kl*zl + kc*vc)

standard:  kz = c,                 kv = d,      kl = 0,               kc = 0
type1:     kz = c_phys + dd/T,     kv = d_high, kl = dc - dd/T,       kc = 0   (dc = c_low - c_phys)
type2:     kz = c_phys + K2/T,     kv = d_high, kl = K1 - K2/T,       kc = 0   (dd = d_low - d_high)
skyhook:   kz = c_phys,            kv = Bp,     kl = 0,               kc = Ba

Type 1 is Type 2 with ``K1 = dc`` and ``K2 = dd`` (no frequency scaling).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .vehicle import Vehicle, damping_from_ratio, stiffness_from_frequency

# Law codes understood by the kernel.
LAW_LINEAR = 0
LAW_SKYHOOK = 1
LAW_SA_NOMINAL = 2
LAW_SA_FORCE = 3
LAW_SA_RESISTANCE = 4

N_COEF = 8  # length of every coefficient vector handed to the kernel

REFERENCE_MODELS = ("passive", "standard", "type1", "type2")
SEMI_ACTIVE_LAWS = ("skyhook_active", "sa_nominal", "sa_force", "sa_resistance")
MODEL_KINDS = REFERENCE_MODELS + SEMI_ACTIVE_LAWS
LINEAR_KINDS = REFERENCE_MODELS + ("skyhook_active",)

_SA_PARAMS = ("Ba", "Ba_ratio", "Bp", "B_min", "B_max", "F_max")
MODEL_PARAMS: dict[str, tuple[str, ...]] = {
    "passive": (),
    "standard": ("fc", "Dc"),
    "type1": ("fc_low", "Dc_low", "Dc_high"),
    "type2": ("fc_low", "Dc_low", "Dc_high"),
    "skyhook_active": ("Ba", "Ba_ratio", "Bp", "F_max"),
    "sa_nominal": ("Ba", "Ba_ratio", "Bp", "F_max"),
    "sa_force": ("Ba", "Ba_ratio", "Bp", "F_max"),
    "sa_resistance": _SA_PARAMS,
}
#: every parameter column a results file may carry, in a stable order
ALL_PARAMS: tuple[str, ...] = ("fc", "Dc", "fc_low", "Dc_low", "Dc_high") + _SA_PARAMS

_LAW_CODE = {"skyhook_active": LAW_SKYHOOK, "sa_nominal": LAW_SA_NOMINAL,
             "sa_force": LAW_SA_FORCE, "sa_resistance": LAW_SA_RESISTANCE}


class ModelError(ValueError):
    """A model kind or parameter set that cannot be evaluated."""


def check_kind(kind: str) -> None:
    if kind not in MODEL_KINDS:
        raise ModelError(f"unknown model kind {kind!r}; known: {', '.join(MODEL_KINDS)}")


def resolve_params(vehicle: Vehicle, kind: str, given: dict | None = None) -> dict[str, float]:
    """Complete a model's parameters, filling what is left out with the vehicle's passive values.

    ``Ba`` and ``Ba_ratio`` (= Ba/Bp) are alternatives; both are returned. ``B_max`` and ``F_max``
    default to infinity (no limit), ``B_min`` to 0.

    Returns
    -------
    dict
        Parameter name -> value, units: frequencies [Hz], ratios [-], coefficients [N s/m], force [N].
    """
    check_kind(kind)
    given = dict(given or {})
    allowed = MODEL_PARAMS[kind]
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise ModelError(f"model {kind!r} takes no parameter {unknown[0]!r}"
                         f" (it takes: {', '.join(allowed) or 'none'})")
    out: dict[str, float] = {}
    if kind == "standard":
        out["fc"] = float(given.get("fc", vehicle.fc_passive))
        out["Dc"] = float(given.get("Dc", vehicle.Dc_passive))
    elif kind in ("type1", "type2"):
        out["fc_low"] = float(given.get("fc_low", vehicle.fc_passive))
        out["Dc_low"] = float(given.get("Dc_low", vehicle.Dc_passive))
        out["Dc_high"] = float(given.get("Dc_high", vehicle.Dc_passive))
    elif kind in SEMI_ACTIVE_LAWS:
        bp = float(given.get("Bp", vehicle.d_phys))
        if "Ba" in given and "Ba_ratio" in given:
            # a resolved set carries both; accept it back when the two agree (with Bp = 0 the
            # ratio is NaN and Ba alone counts)
            ratio = float(given["Ba_ratio"])
            if math.isnan(ratio) and bp == 0:
                given.pop("Ba_ratio")
            elif not math.isclose(float(given["Ba"]), ratio * bp, rel_tol=1e-9, abs_tol=1e-9):
                raise ModelError(f"model {kind!r}: give either Ba or Ba_ratio, not both")
        if "Ba_ratio" in given:
            ba = float(given["Ba_ratio"]) * bp
        else:
            ba = float(given.get("Ba", 0.0))
        out["Bp"] = bp
        out["Ba"] = ba
        out["Ba_ratio"] = ba / bp if bp != 0 else math.nan
        out["F_max"] = float(given.get("F_max", math.inf))
        if kind == "sa_resistance":
            out["B_min"] = float(given.get("B_min", 0.0))
            out["B_max"] = float(given.get("B_max", math.inf))
    for name, value in out.items():
        if math.isnan(value) and name != "Ba_ratio":
            raise ModelError(f"model {kind!r}: parameter {name} is NaN")
    return out


def params_of_row(row) -> dict[str, float]:
    """The parameters of a results row (any mapping with ``model`` and parameter columns) that its
    model takes; NaN columns are left out, and ``Ba_ratio`` when ``Ba`` is there (they agree)."""
    kind = row["model"]
    out = {}
    for p in MODEL_PARAMS[kind]:
        v = row.get(p, math.nan) if hasattr(row, "get") else row[p]
        if v is not None and not (isinstance(v, float) and math.isnan(v)):
            out[p] = float(v)
    if "Ba" in out:
        out.pop("Ba_ratio", None)
    return out


@dataclass(frozen=True)
class LinearGains:
    """``Fcw = -(kz*zcw + kv*vcw + kl*zl + kc*vc)`` plus the share of it that the spring-mount
    actuator carries beyond the coil spring: ``Fs = -c_phys*zcw - (ks_z*zcw + ks_l*zl)``."""

    kz: float
    kv: float
    kl: float
    kc: float
    ks_z: float
    ks_l: float
    uses_filter: bool


def type2_gains(vehicle: Vehicle, c_low: float, d_low: float, d_high: float) -> tuple[float, float]:
    """Type 2 products ``K1 = k1*dc`` and ``K2 = k2*dd`` [N/m, N s/m], computed directly so that
    ``dc = 0`` or ``dd = 0`` need no division (SPEC 2)."""
    T = vehicle.T
    w = 2.0 * math.pi * vehicle.f_scale_hz
    dc = c_low - vehicle.c_phys
    dd = d_low - d_high
    return dc - T * w * w * dd, dd + T * dc


def linear_gains(vehicle: Vehicle, kind: str, params: dict[str, float]) -> LinearGains | None:
    """Gains of a linear law, or ``None`` for the switching (nonlinear) semi-active laws."""
    p = resolve_params(vehicle, kind, params)
    c_phys, mc, T = vehicle.c_phys, vehicle.mc, vehicle.T
    if kind == "passive":
        return LinearGains(c_phys, vehicle.d_phys, 0.0, 0.0, 0.0, 0.0, False)
    if kind == "standard":
        c = stiffness_from_frequency(mc, p["fc"])
        d = damping_from_ratio(p["Dc"], c, mc)
        return LinearGains(c, d, 0.0, 0.0, c - c_phys, 0.0, False)
    if kind in ("type1", "type2"):
        c_low = stiffness_from_frequency(mc, p["fc_low"])
        # both damping coefficients refer to the emulated low-frequency stiffness (SPEC 1)
        d_low = damping_from_ratio(p["Dc_low"], c_low, mc)
        d_high = damping_from_ratio(p["Dc_high"], c_phys if vehicle.d_high_ref == "c_phys" else c_low, mc)
        if kind == "type1":
            k1, k2 = c_low - c_phys, d_low - d_high
        else:
            k1, k2 = type2_gains(vehicle, c_low, d_low, d_high)
        return LinearGains(c_phys + k2 / T, d_high, k1 - k2 / T, 0.0, 0.0, k1, True)
    if kind == "skyhook_active" and math.isinf(p["F_max"]):
        return LinearGains(c_phys, p["Bp"], 0.0, p["Ba"], 0.0, 0.0, False)
    return None


def kernel_coefficients(vehicle: Vehicle, kind: str, params: dict[str, float]) -> tuple[int, np.ndarray]:
    """Law code and flat coefficient vector (length :data:`N_COEF`) for the kernel.

    Linear laws: ``[kz, kv, kl, kc, ks_z, ks_l, c_phys, 0]``.
    Damper laws: ``[c_phys, Bp, Ba, B_min, B_max, F_max, 0, 0]``.
    """
    coef = np.zeros(N_COEF)
    if kind in REFERENCE_MODELS:
        g = linear_gains(vehicle, kind, params)
        coef[:7] = (g.kz, g.kv, g.kl, g.kc, g.ks_z, g.ks_l, vehicle.c_phys)
        return LAW_LINEAR, coef
    p = resolve_params(vehicle, kind, params)
    coef[:6] = (vehicle.c_phys, p["Bp"], p["Ba"], p.get("B_min", 0.0), p.get("B_max", math.inf),
                p["F_max"])
    return _LAW_CODE[kind], coef


def damper_extremes(vehicle: Vehicle, kind: str, params: dict[str, float]) -> list[LinearGains]:
    """Linear systems that bound a switching law's dynamics, for the RK4 step-size check.

    A semi-active law switches between its passive part and the full controlled law (skyhook
    ``Bp vcw + Ba vc``); the stiffest of these sets the stable step. The resistance law with a
    finite ``B_max`` never realises the skyhook law: its force is ``b vcw`` with ``b`` clipped to
    ``[B_min, B_max]``, so it moves between the dampers ``Bp``, ``B_min`` and ``B_max`` only.
    """
    p = resolve_params(vehicle, kind, params)
    c = vehicle.c_phys
    passive = LinearGains(c, p["Bp"], 0.0, 0.0, 0.0, 0.0, False)
    if kind == "sa_resistance" and math.isfinite(p["B_max"]):
        return [passive] + [LinearGains(c, b, 0.0, 0.0, 0.0, 0.0, False) for b in (p["B_min"], p["B_max"])]
    return [passive, LinearGains(c, p["Bp"], 0.0, p["Ba"], 0.0, 0.0, False)]
