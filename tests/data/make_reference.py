"""Reference outputs of the implementation as it stood before a refactor (see README.md here).

Run from the repository root: ``python tests/data/make_reference.py``. Only regenerate when a
change is *meant* to change the numbers, and say so in the commit.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))

from suspsweep import load_config  # noqa: E402
from suspsweep.compare import compare  # noqa: E402
from suspsweep.sweep import run_sweep  # noqa: E402

HERE = Path(__file__).resolve().parent
SWEEPS = {  # name -> (config, overrides): short roads keep the files small and the tests fast
    "reference_quick": ("configs/quick.yaml", []),
    "reference_whitlock": ("configs/whitlock_semiactive.yaml", ["simulation.duration=12", "simulation.t_settle=2",
                                                                "models[0].grid.F_max=[800.0, .inf]"]),
    "reference_resistance": ("configs/whitlock_semiactive.yaml", [
        "simulation.duration=12", "simulation.t_settle=2", "models[0].kind=sa_resistance",
        "models[0].grid.B_max=[3000.0, .inf]", "models[0].grid.B_min=[0.0, 300.0]"]),
}


def record_digest(values) -> str:
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(values, dtype="<f8").tobytes()).hexdigest()


def main() -> None:
    for name, (cfg, over) in SWEEPS.items():
        df = run_sweep(load_config(ROOT / cfg, over), jobs=1)
        df.to_parquet(HERE / f"{name}.parquet", index=False)
        print(f"{name}: {len(df)} points")
    cfg = load_config(ROOT / "configs/table1_country_road.yaml")
    long, runs = compare(cfg, record_every=50)
    ref = {"metrics": [{k: (v if isinstance(v, str) else float(v)) for k, v in row.items()}
                       for row in long.to_dict("records")],
           # every 50th sample of every recorded channel, as the SHA-256 of its float64 bytes
           "records": [{"controller": r.controller, "speed_kmh": r.speed_kmh,
                        "sha256": record_digest(r.record.to_numpy())} for r in runs]}
    (HERE / "reference_closedloop_table1.json").write_text(json.dumps(ref))
    print(f"closed loop: {len(runs)} runs")


if __name__ == "__main__":
    main()
