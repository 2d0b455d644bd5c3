"""Bad input never reaches the inside: mutations of configs/quick.yaml give exit 0 or a one-line
exit 2 naming the file, never an internal error, and a refused run writes nothing.

The named cases are the ones a fuzz run of 210 mutations found before they were fixed; the random
part (fixed seed, a time budget) keeps looking.
"""
import copy
import random
import time
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from suspsweep.cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
QUICK = yaml.safe_load((ROOT / "configs" / "quick.yaml").read_text())
QUICK["simulation"].update(duration=2.2, t_settle=0.2)
QUICK.pop("output")
BUDGET_S = 45.0


def check(tmp_path, text: str) -> int:
    """validate, then (if valid) run; both exit 0 or exit 2 with one line naming the file."""
    cfg = tmp_path / "fuzz.yaml"
    cfg.write_bytes(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text)
    out = tmp_path / "out" / "r.parquet"
    res = runner.invoke(app, ["validate", str(cfg)])
    assert res.exit_code in (0, 2), (text[:300], res.output, res.exception)
    if res.exit_code == 2:
        _one_line(res.output, cfg)
        return 2
    res = runner.invoke(app, ["run", str(cfg), "--out", str(out), "--quiet", "--jobs", "1"])
    assert res.exit_code in (0, 2), (text[:300], res.output, res.exception)
    if res.exit_code == 2:
        _one_line(res.output, cfg)
        assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir()), "a refused run wrote files"
    else:
        out.unlink()
        assert not out.with_name(out.name + ".parts").exists()
    return res.exit_code


def _one_line(output: str, cfg: Path) -> None:
    lines = output.strip().splitlines()
    assert len(lines) == 1, output
    assert lines[0].startswith(f"suspsweep: error: {cfg}"), output
    assert all(ch.isprintable() for ch in lines[0]), repr(lines[0])


def dump(raw) -> str:
    return yaml.safe_dump(raw, sort_keys=False)


def edited(path: str, value):
    raw = copy.deepcopy(QUICK)
    node = raw
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    node[int(keys[-1]) if keys[-1].isdigit() else keys[-1]] = value
    return dump(raw)


BILLION_LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [" + ", ".join([f"*{chr(97 + i)}"] * 9) + "]\n" for i in range(8))

NAMED = {
    "vehicle.fc_phys 1e-300": (edited("vehicle.fc_phys", 1e-300), "vehicle.fc_phys"),
    "vehicle.mc 1e-300": (edited("vehicle.mc", 1e-300), "vehicle.mc"),
    "grid fc 1e300": (edited("models.0.grid.fc", [1e300]), "models[0].grid.fc"),
    "grid by step 1e-12": (edited("models.0.grid.fc", {"start": 0.5, "stop": 1.5, "step": 1e-12}), "execution.max_points"),
    "grid by num 1e12": (edited("models.0.grid.fc", {"start": 0.5, "stop": 1.5, "num": 10 ** 12}), "execution.max_points"),
    "billion laughs": (dump(QUICK) + BILLION_LAUGHS, "expands to more than"),
    "900 levels deep": (dump(QUICK) + "deep: " + "[" * 900 + "]" * 900 + "\n", "nested deeper than"),
    "grid start -.inf": (dump(QUICK).replace("fc: [0.8, 1.2, 1.6]", "fc: {start: -.inf, stop: 1.0, step: 0.1}")
                         if "fc: [0.8, 1.2, 1.6]" in dump(QUICK) else edited("models.0.grid.fc", {"start": float("-inf"), "stop": 1.0, "step": 0.1}),
                         "must be a finite number"),
    "simulation.dt 1e300": (edited("simulation.dt", 1e300), "simulation.dt"),
    "NUL byte": (dump(QUICK).replace("name: quick", "name: qu\x00ick"), "NUL byte"),
    "duplicate simulation block": (dump(QUICK) + "simulation: {duration: 1.0}\n", "duplicate key 'simulation'"),
    "road speed nan": (edited("road.speed_kmh", float("nan")), "road.speed_kmh: must be a finite number"),
    "dt 30 with a 22 s road": (edited("simulation.dt", 30), "simulation.dt"),
    "tiny wheel mass": (edited("vehicle.mw", 1e-9), "vehicle.mw"),
}


@pytest.mark.parametrize("name", list(NAMED))
def test_named_bad_configs_are_one_line_exit_2(tmp_path, name):
    text, expected = NAMED[name]
    assert check(tmp_path, text) == 2
    cfg = tmp_path / "fuzz.yaml"
    assert expected in runner.invoke(app, ["validate", str(cfg)]).output


NASTY = [0, -1, 1e-300, 1e300, -1e300, float("inf"), float("-inf"), float("nan"), "abc", "", None, [], {}, [[]],
         True, 10 ** 30, 0.5, 2, "B", "Z", [1e-12], {"start": 1, "stop": 0, "step": 0.1},
         {"start": 0, "stop": 1, "num": 0}, "\x07bell", "x" * 5000]


def _paths(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


def _mutate(rng: random.Random) -> str:
    raw = copy.deepcopy(QUICK)
    for _ in range(rng.randint(1, 3)):
        paths = list(_paths(raw))
        path = rng.choice(paths)
        node = raw
        for k in path[:-1]:
            node = node[k]
        op = rng.random()
        if op < 0.7:
            node[path[-1]] = copy.deepcopy(rng.choice(NASTY))
        elif op < 0.85 and isinstance(node, dict):
            del node[path[-1]]
        elif isinstance(node, dict):
            node[path[-1] + "_x" if isinstance(path[-1], str) else "x"] = 1
    text = dump(raw)
    if rng.random() < 0.1:  # text-level damage
        cut = rng.randrange(len(text))
        text = text[:cut] + rng.choice(["\x00", ":", "- ", "&a", "*b", "\t", "{", "]", "\ufffd"]) + text[cut:]
    return text


def test_random_mutations_never_reach_the_inside(tmp_path):
    """A fixed-seed stream of mutations within a time budget; counts are printed with -s."""
    rng = random.Random(20261214)
    counts = {0: 0, 2: 0}
    start = time.monotonic()
    n = 0
    while time.monotonic() - start < BUDGET_S and n < 400:
        sub = tmp_path / f"m{n}"
        sub.mkdir()
        counts[check(sub, _mutate(rng))] += 1
        n += 1
    print(f"fuzz: {n} mutations, {counts[0]} accepted, {counts[2]} refused")
    assert n >= 30 and counts[2] > 0
