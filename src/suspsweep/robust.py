"""Robust settings of a scenario sweep: the worst comfort regret of every setting over the scenarios.

Pure numerics on result frames. In scenario ``s``, the regret of a setting with safety ``x``
(``fdyn_rms`` [N]) and comfort ``y`` (``zc_iso_rms`` [m/s^2]) is how much more discomfort it costs
than the best setting of that scenario that loads the tire no more::

    regret_s = y / F_s(x) - 1,   F_s(x) = min { y_f : x_f <= x, f on scenario s's front }

``F_s`` is the scenario's attainment staircase, so the regret is 0 exactly on the scenario's own
front and positive elsewhere. A setting's worst regret is its largest over all scenarios; the
robust settings minimise it. Settings that lie on every scenario's front have worst regret 0.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .errors import SuspsweepError
from .models import MODEL_PARAMS
from .pareto import DEFAULT_X, DEFAULT_Y, front_mask_2d


def attainment(front_x: np.ndarray, front_y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``F(x)``: the smallest front ``y`` among front points with ``x_f <= x`` (inf below the front)."""
    order = np.argsort(front_x, kind="stable")
    fx, best = front_x[order], np.minimum.accumulate(front_y[order])
    idx = np.searchsorted(fx, x, side="right") - 1
    return np.where(idx >= 0, best[np.clip(idx, 0, None)], np.inf)


def regret_table(results: pd.DataFrame, model: str, x: str = DEFAULT_X, y: str = DEFAULT_Y,
                 feasible_only: bool = False) -> pd.DataFrame:
    """One row per setting of ``model`` present in every scenario: its parameters, its regret in
    each scenario (``regret_<id>``), ``worst_regret`` and ``worst_scenario``; sorted by
    ``worst_regret``. ``feasible_only`` keeps settings that pass ``safety_ok`` and ``travel_ok`` in
    every scenario (the fronts are then those of the feasible points)."""
    if "scenario_id" not in results.columns:
        raise SuspsweepError("robust needs a scenario sweep (no column 'scenario_id')")
    rows = results[(results["model"] == model) & (results["status"] == "ok")].dropna(subset=[x, y])
    if feasible_only:
        rows = rows[rows["safety_ok"].astype(bool) & rows["travel_ok"].astype(bool)]
    if rows.empty:
        raise SuspsweepError(f"no {'feasible ' if feasible_only else ''}ok points of model {model!r}")
    params = [p for p in MODEL_PARAMS[model] if p in rows.columns and rows[p].notna().any()]
    scenarios = sorted(int(s) for s in results["scenario_id"].unique())
    table = None
    for s in scenarios:
        g = rows[rows["scenario_id"] == s]
        if g.empty:
            raise SuspsweepError(f"scenario {s} has no {'feasible ' if feasible_only else ''}ok point of {model!r}")
        gx, gy = g[x].to_numpy(), g[y].to_numpy()
        m = front_mask_2d(gx, gy)
        r = g[params].copy()
        r[f"regret_{s}"] = gy / attainment(gx[m], gy[m], gx) - 1.0
        table = r if table is None else table.merge(r, on=params, how="inner")
    cols = [f"regret_{s}" for s in scenarios]
    if table.empty:
        raise SuspsweepError(f"no setting of {model!r} is {'feasible and ' if feasible_only else ''}ok in every scenario")
    reg = table[cols].to_numpy()
    table["worst_regret"] = reg.max(axis=1)
    table["worst_scenario"] = np.array(scenarios)[reg.argmax(axis=1)]
    return table.sort_values(["worst_regret"] + params, kind="stable").reset_index(drop=True)


def own_optimum_regrets(results: pd.DataFrame, table: pd.DataFrame, model: str, x: str = DEFAULT_X,
                        y: str = DEFAULT_Y) -> pd.DataFrame:
    """For each scenario, its own comfort-optimal and safety-optimal settings (ends of its front,
    among ``table``'s settings) and their worst regret in the other scenarios."""
    params = [c for c in table.columns if c in MODEL_PARAMS[model]]
    regret_cols = [c for c in table.columns if c.startswith("regret_")]
    rows = results[(results["model"] == model) & (results["status"] == "ok")]
    rows = rows.merge(table[params], on=params, how="inner")
    out = []
    for col in regret_cols:
        s = int(col.split("_")[1])
        g = rows[rows["scenario_id"] == s]
        for end, pick in (("comfort", g[y].idxmin()), ("safety", g[x].idxmin())):
            setting = g.loc[pick, params]
            hit = table[np.all(np.isclose(table[params].to_numpy(), setting.to_numpy(dtype=float)), axis=1)].iloc[0]
            others = [c for c in regret_cols if c != col]
            worst = max(hit[others], default=0.0) if others else 0.0
            where = int(max(others, key=lambda c: hit[c]).split("_")[1]) if others else s
            out.append({"scenario_id": s, "end": end, **setting.to_dict(), "worst_regret_elsewhere": float(worst),
                        "in_scenario": where})
    return pd.DataFrame(out)
