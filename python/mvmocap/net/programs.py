"""The package's native programs (mvmocap-server, mvmocap-sensor, mvmocap-capture), found."""

from __future__ import annotations

import os
import shutil
import sys
import sysconfig
from pathlib import Path

__all__ = ["native_binary", "server_binary"]


def native_binary(name: str) -> str:
    """Path of a native program of the package (mvmocap-server, mvmocap-sensor, mvmocap-capture):
    $MVMOCAP_SERVER / $MVMOCAP_SENSOR / ..., this environment's bin/, or PATH."""
    variable = "MVMOCAP_" + name.removeprefix("mvmocap-").upper()
    env = os.environ.get(variable)
    if env:
        return env
    for folder in (Path(sysconfig.get_path("scripts")), Path(sys.executable).parent):
        if (folder / name).is_file():
            return str(folder / name)
    found = shutil.which(name)
    if found:
        return found
    raise FileNotFoundError(f"{name} not found (install the package, or set {variable})")


def server_binary() -> str:
    """Path of the native mvmocap-server: $MVMOCAP_SERVER, this environment's bin/, or PATH."""
    return native_binary("mvmocap-server")
