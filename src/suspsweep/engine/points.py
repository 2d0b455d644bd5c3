"""The points of a sweep as numpy columns, and the checks made on all of them before anything runs.

Orchestration, numpy only (no pandas, no numba): ``suspsweep validate`` runs these checks and
starts fast. A sweep's points are held column-wise: ``point_id``, ``model`` and every parameter
column of the models present (resolved values, NaN where a parameter does not apply).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from suspsweep.config import StudyConfig, axis_values
from suspsweep.physics.models import ALL_PARAMS, MODEL_PARAMS, resolve_columns
from suspsweep.physics.roads import Road
from suspsweep.errors import StepSizeError
from suspsweep.engine.inputs import build_road, replicate_roads
from suspsweep.engine.evaluation import stable_columns
from suspsweep.errors import SweepError

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True)
class GridBlock:
    """One model's grid: the Cartesian product of its axes (the last varies fastest), point ids
    ``start .. start + size - 1``."""

    kind: str
    names: tuple[str, ...]
    axes: tuple[np.ndarray, ...]
    start: int
    size: int

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.size for a in self.axes)


@dataclass(frozen=True)
class PointGrid:
    """The points of one config (or one scenario) without their columns: every model's axes and
    its first point id. :meth:`columns` unravels any ids into the columns
    :func:`point_columns` gives, so a chunk of points is built from its ids alone (a few hundred
    bytes of grid, not 8 bytes per point and column) and memory does not grow with the study."""

    vehicle: object  # suspsweep.physics.vehicle.Vehicle
    params: tuple[str, ...]  #: the parameter columns of the models present, in :data:`ALL_PARAMS` order
    blocks: tuple[GridBlock, ...]
    #: columns of one value for every point (a scenario's ``scenario_id`` and assignments): name -> (value, dtype)
    constants: tuple[tuple[str, object, str], ...] = ()

    @property
    def start(self) -> int:
        return self.blocks[0].start if self.blocks else 0

    @property
    def size(self) -> int:
        return sum(b.size for b in self.blocks)

    @property
    def column_names(self) -> list[str]:
        """The names of :meth:`columns`, in order."""
        return ["point_id", *(name for name, _, _ in self.constants), "model", *self.params]

    def columns(self, ids: np.ndarray) -> dict[str, np.ndarray]:
        """``point_id``, the constant columns, ``model`` and the parameter columns of the points
        ``ids`` (increasing, within this grid); resolved values, NaN where a parameter does not
        apply to a point's model."""
        ids = np.asarray(ids, dtype=np.int64)
        n = len(ids)
        data: dict[str, np.ndarray] = {"point_id": ids}
        for name, value, dtype in self.constants:
            data[name] = np.full(n, value, dtype=dtype)
        model = np.empty(n, dtype=object)
        params = {c: np.full(n, math.nan) for c in self.params}
        for b in self.blocks:
            lo, hi = np.searchsorted(ids, [b.start, b.start + b.size])
            if lo == hi:
                continue
            local = ids[lo:hi] - b.start
            index = np.unravel_index(local, b.shape) if b.axes else ()
            given = {name: axis[i] for name, axis, i in zip(b.names, b.axes, index)}
            model[lo:hi] = b.kind
            for c, v in resolve_columns(self.vehicle, b.kind, given, hi - lo).items():
                if c in params:
                    params[c][lo:hi] = v
        data["model"] = model
        data.update(params)
        return data


def point_grid(cfg: StudyConfig, start: int = 0, constants=()) -> PointGrid:
    """The :class:`PointGrid` of a config: models in config order, point ids from ``start``."""
    kinds = [m.kind for m in cfg.models]
    params = tuple(p for p in ALL_PARAMS if any(p in MODEL_PARAMS[k] for k in kinds))
    blocks, offset = [], start
    for m in cfg.models:
        names = tuple(m.grid)
        axes = tuple(np.ascontiguousarray(axis_values(m.grid[n]).astype(float)) for n in names)
        size = int(np.prod([a.size for a in axes])) if axes else 1
        blocks.append(GridBlock(m.kind, names, axes, offset, size))
        offset += size
    return PointGrid(cfg.vehicle_obj, params, tuple(blocks), tuple(constants))


def point_columns(cfg: StudyConfig) -> dict[str, np.ndarray]:
    """All points of a config as columns: ``point_id``, ``model`` and every parameter column of the
    models present (resolved values; NaN where a parameter does not apply to a point's model).

    Each model's grid is the Cartesian product of its axes, in the order the axes are written
    (the last axis varies fastest); models follow each other in config order. For a large study
    use :func:`point_grid` and build the columns of a range of ids at a time.
    """
    grid = point_grid(cfg)
    return grid.columns(np.arange(grid.size, dtype=np.int64))


def expand_points(cfg: StudyConfig) -> pd.DataFrame:
    """:func:`point_columns` as a pandas.DataFrame."""
    import pandas as pd

    return pd.DataFrame(point_columns(cfg))


def sweep_size(cfg: StudyConfig) -> dict[str, int]:
    """Points per model kind (in config order) and in total, without building them."""
    out: dict[str, int] = {}
    for m in cfg.models:
        n = int(np.prod([axis_values(a).size for a in m.grid.values()])) if m.grid else 1
        out[m.kind] = out.get(m.kind, 0) + n
    out["total"] = sum(out.values())
    return out


def model_blocks(models: np.ndarray):
    """``(kind, indices)`` of every model kind in a column of model names, in order of appearance."""
    kinds, first = np.unique(models, return_index=True)
    for kind in kinds[np.argsort(first)]:
        yield str(kind), np.nonzero(models == kind)[0]


def resolved_of(points, kind: str, idx: np.ndarray) -> dict[str, np.ndarray]:
    """The resolved parameter columns of one kind's rows of ``points`` (columns or a DataFrame,
    which hold resolved values)."""
    return {p: np.asarray(points[p])[idx] for p in MODEL_PARAMS[kind]}


#: points per block of the preflight's step check: bounds its memory whatever the study's size
PREFLIGHT_BLOCK = 1 << 16


@dataclass
class Preflight:
    """Everything a sweep checks before it creates a file: its points (a :class:`PointGrid`), its
    road, each point's stability (RK4: the step-size check has passed for every point; None for the
    exact path, where every point is stable), and the roads of replicates 1 .. N-1
    (``simulation.replicates``; empty for one)."""

    grid: PointGrid
    road: Road | None
    flags: np.ndarray | None  #: bool per point (RK4), one byte each; None: all stable
    replicas: tuple[Road, ...] = ()

    @property
    def stable(self) -> np.ndarray:
        """Stability of every point (bool per point)."""
        return np.ones(self.grid.size, dtype=bool) if self.flags is None else self.flags

    @property
    def unstable(self) -> int:
        return 0 if self.flags is None else int((~self.flags).sum())

    @property
    def columns(self) -> dict[str, np.ndarray]:
        """Every point's columns (:func:`point_columns`): for small studies and tests."""
        return self.grid.columns(np.arange(self.grid.start, self.grid.start + self.grid.size))

    @property
    def points(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame(self.columns)


def preflight(cfg: StudyConfig, start: int = 0, constants=()) -> Preflight:
    """Lay out the points, build the road (reading its file) and check every point's RK4 step, on
    blocks of :data:`PREFLIGHT_BLOCK` points (memory independent of the study's size).

    Raises
    ------
    SweepError
        One line naming the config and the key (``simulation.dt`` for a step too large for a
        point, ``road.file`` for a profile that cannot be used).
    """
    grid = point_grid(cfg, start, constants)
    if cfg.simulation.method == "exact":
        return Preflight(grid, None, None)
    road = build_road(cfg)
    vehicle = cfg.vehicle_obj
    stable = np.ones(grid.size, dtype=bool)
    for b in grid.blocks:
        for lo in range(0, b.size, PREFLIGHT_BLOCK):
            ids = np.arange(b.start + lo, b.start + min(b.size, lo + PREFLIGHT_BLOCK), dtype=np.int64)
            cols = grid.columns(ids)
            try:
                stable[ids - grid.start] = stable_columns(vehicle, b.kind, resolved_of(cols, b.kind, slice(None)),
                                                          len(ids), road.dt)
            except StepSizeError as exc:
                raise SweepError(f"{cfg.source}: {exc}") from None
    return Preflight(grid, road, stable, replicate_roads(cfg))
