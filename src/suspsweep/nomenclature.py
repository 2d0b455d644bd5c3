"""Names and units of every column suspsweep writes (pure data, no I/O).

The units go into each Parquet field's metadata (key ``unit``), so that a results file explains
itself in any Arrow reader; ``docs/nomenclature.md`` lists the same table with descriptions.
"""
from __future__ import annotations

#: column -> (unit, description); "-" is dimensionless, "" a label or flag
COLUMNS: dict[str, tuple[str, str]] = {
    "point_id": ("", "index of the point in the sweep (0-based)"),
    "model": ("", "model kind"),
    "fc": ("Hz", "standard: natural frequency of the chassis on the spring"),
    "Dc": ("-", "standard: damping ratio"),
    "fc_low": ("Hz", "Type 1/2: low-frequency natural frequency"),
    "Dc_low": ("-", "Type 1/2: low-frequency damping ratio"),
    "Dc_high": ("-", "Type 1/2: high-frequency damping ratio"),
    "Ba": ("N s/m", "semi-active: skyhook (active) damping coefficient"),
    "Ba_ratio": ("-", "semi-active: Ba / Bp"),
    "Bp": ("N s/m", "semi-active: passive damping coefficient"),
    "B_min": ("N s/m", "sa_resistance: smallest damping coefficient"),
    "B_max": ("N s/m", "sa_resistance: largest damping coefficient"),
    "F_max": ("N", "semi-active: damper force limit"),
    "zc_acc_rms": ("m/s^2", "rms chassis acceleration"),
    "zc_iso_rms": ("m/s^2", "rms ISO 2631-1 Wk weighted chassis acceleration"),
    "zc_acc_max": ("m/s^2", "largest |chassis acceleration|"),
    "fdyn_rms": ("N", "rms dynamic tire load"),
    "fdyn_min": ("N", "most negative dynamic tire load (unloading)"),
    "zcw_rms": ("m", "rms suspension deflection zc - zw"),
    "zcw_min": ("m", "smallest suspension deflection (compression)"),
    "zcw_max": ("m", "largest suspension deflection (rebound)"),
    "p_plus": ("W", "mean positive actuator power"),
    "fa_rms": ("N", "rms actuator (controlled) damper force"),
    "fa_max": ("N", "largest |actuator damper force|"),
    "safety_ok": ("", "fdyn_rms <= static tire load / 3"),
    "travel_ok": ("", "deflection inside the travel limits"),
    "status": ("", "ok, unstable or diverged"),
    "front_index": ("", "position along the Pareto front, 0 at the comfort end"),
    "q": ("-", "normalised position along the front (0 comfort, 2 safety)"),
    # time series
    "t": ("s", "time"),
    "zc_acc": ("m/s^2", "chassis acceleration"),
    "zc_iso": ("m/s^2", "Wk weighted chassis acceleration"),
    "fdyn": ("N", "dynamic tire load"),
    "zcw": ("m", "suspension deflection"),
    "vcw": ("m/s", "suspension deflection velocity"),
    "fcw": ("N", "suspension force on the chassis"),
    "p_act": ("W", "actuator power"),
}


def units_of(columns) -> dict[str, str]:
    """Column -> unit for the known columns among ``columns``."""
    return {c: COLUMNS[c][0] for c in columns if c in COLUMNS}
