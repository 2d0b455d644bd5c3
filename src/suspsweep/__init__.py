"""suspsweep: conflict diagrams for passive, frequency-selective and semi-active quarter-car suspensions.

Library entry points (all usable from a notebook):

* :func:`load_config` - read and validate a YAML sweep config
* :func:`run_sweep` - every point of a config, as a pandas.DataFrame
* :func:`simulate_one` - one point, optional time series
* :mod:`suspsweep.linear` - state space, eigenvalues, exact rms, frequency responses
* :mod:`suspsweep.iso2631` - ISO 2631-1 weighting (``weighting_gain``)
"""
from __future__ import annotations

# the one place the version is written (pyproject.toml reads it from here): importlib.metadata
# would cost every command, ``--help`` included, about 0.05 s
__version__ = "0.1.0"

# one numba cache whatever starts the tool (make, the CLI, a notebook, a worker), set before any
# kernel module imports numba (docs/sweep.md)
from .jitcache import use_cache_dir as _use_cache_dir  # noqa: E402

_use_cache_dir()

# Nothing heavy is imported here: ``suspsweep --help`` and ``suspsweep validate`` must start fast,
# so the entry points load their modules (numba, scipy, pandas) on first use (PEP 562).
_LAZY = {"iso2631": ("iso2631", None), "linear": ("linear", None), "models": ("models", None),
         "roads": ("roads", None), "ConfigError": ("config", "ConfigError"), "load_config": ("config", "load_config"),
         "simulate_one": ("simulate", "simulate_one"), "run_sweep": ("sweep", "run_sweep"),
         "Vehicle": ("vehicle", "Vehicle")}

__all__ = ["__version__", "ConfigError", "Vehicle", "iso2631", "linear", "load_config", "models",
           "roads", "run_sweep", "simulate_one"]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'suspsweep' has no attribute {name!r}")
    import importlib

    module, attr = _LAZY[name]
    mod = importlib.import_module(f".{module}", __name__)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
