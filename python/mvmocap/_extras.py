"""Optional dependencies, installed as extras of the package: ``mvmocap[viewer]`` (Rerun),
``mvmocap[streams]`` (LSL and OSC), ``mvmocap[plots]`` (matplotlib), ``mvmocap[batch]`` (Dask, pandas,
pyarrow), ``mvmocap[all]``.

``require`` imports one where a feature needs it, or raises ``MissingExtra`` naming the extra to
install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

# The top-level module -> the extra that installs it (pyproject.toml's optional-dependencies).
EXTRA_OF = {"rerun": "viewer", "pylsl": "streams", "pythonosc": "streams", "matplotlib": "plots",
            "distributed": "batch", "pandas": "batch", "pyarrow": "batch"}


class MissingExtra(ImportError):
    """A feature's optional dependency is not installed; the message says which extra brings it."""


def require(module: str, feature: str) -> ModuleType:
    """Imports `module` (e.g. 'matplotlib.pyplot') for `feature` (e.g. 'the demo's plots')."""
    top = module.split(".")[0]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        extra = EXTRA_OF[top]
        raise MissingExtra(f"{feature} needs the '{extra}' extra ({top} is not installed): "
                           f"pip install 'mvmocap[{extra}]'") from exc
