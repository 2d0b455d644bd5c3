"""The package's layers: physics at the bottom, the command line on top, no import running upward.

Every module of ``src/suspsweep`` is read (not imported) and each of its ``import`` statements,
module-level or inside a function, is checked against the layer table below; see README's
"Layout" section.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "suspsweep"

#: (module or subpackage, layer); a module may import its own layer and the layers below it
LAYERS = (
    ("suspsweep.errors", 0), ("suspsweep.interrupt", 0),
    ("suspsweep.physics", 1),
    ("suspsweep.config", 2), ("suspsweep.scenarios", 2),
    ("suspsweep.files", 3),
    ("suspsweep.engine", 4),
    ("suspsweep.analysis", 5), ("suspsweep.closedloop", 5),
    ("suspsweep.plots", 6), ("suspsweep.explore", 6),
    ("suspsweep.report", 7),
    ("suspsweep.cli", 8), ("suspsweep.__main__", 9),
)
#: the package's face sets numba's cache folder before any kernel loads (README, "Layout")
FACE = "suspsweep"


def layer(module: str) -> int:
    for prefix, rank in LAYERS:
        if module == prefix or module.startswith(prefix + "."):
            return rank
    raise AssertionError(f"{module} is on no layer: add it to LAYERS and to README's layout")


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, package: Path = PACKAGE) -> list[tuple[int, str]]:
    """(line, module) of every suspsweep module that ``path`` imports, also inside functions."""
    me = module_name(path, package)
    here = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                mod = base + (f".{node.module}" if node.module else "")
            else:
                mod = node.module or ""
            if mod == "suspsweep" or mod.startswith("suspsweep."):
                names = [f"{mod}.{a.name}" for a in node.names]
                # `from suspsweep.physics import models` imports the module suspsweep.physics.models
                out += [(node.lineno, n if (package.parent / (n.replace(".", "/") + ".py")).exists() else mod) for n in names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("suspsweep")]
    return out


MODULES = sorted(PACKAGE.rglob("*.py"))


def upward_imports(path: Path, package: Path = PACKAGE) -> list[str]:
    me = module_name(path, package)
    if me == FACE:
        return []
    return [f"line {line}: {mod} (layer {layer(mod)})" for line, mod in imports_of(path, package)
            if mod != "suspsweep" and layer(mod) > layer(me)]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_no_module_imports_a_layer_above_its_own(path):
    upward = upward_imports(path)
    assert not upward, f"{module_name(path)} (layer {layer(module_name(path))}) imports upward: " + "; ".join(upward)


def test_physics_imports_nothing_but_physics_and_errors():
    for path in sorted((PACKAGE / "physics").rglob("*.py")):
        for line, mod in imports_of(path):
            assert mod.startswith("suspsweep.physics") or mod == "suspsweep.errors", \
                f"{module_name(path)} line {line} imports {mod}"


def test_no_module_imports_another_modules_private_names():
    for path in MODULES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("suspsweep")):
                private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
                assert not private, f"{module_name(path)} line {node.lineno} imports private {private}"


def test_an_upward_import_inside_a_function_is_found(tmp_path):
    # the check itself, on a throwaway package: physics importing the engine lazily is upward
    package = tmp_path / "suspsweep"
    (package / "physics").mkdir(parents=True)
    (package / "engine").mkdir()
    (package / "engine" / "sweep.py").write_text("def run_sweep():\n    pass\n")
    bad = package / "physics" / "models.py"
    bad.write_text("def f():\n    from ..engine.sweep import run_sweep\n    return run_sweep\n")
    assert upward_imports(bad, package) == ["line 2: suspsweep.engine.sweep (layer 4)"]
    (package / "physics" / "roads.py").write_text("from suspsweep.physics import models\n")
    assert upward_imports(package / "physics" / "roads.py", package) == []
