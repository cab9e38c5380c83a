"""What the commands share: the help formatter, user errors, scene files."""

from __future__ import annotations

import argparse
import textwrap
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np

import mvmocap as mm


class Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown where there is one; the line breaks of a description or epilog kept (an
    example a line, its continuation indented); options never broken at their hyphens."""

    def _fill_text(self, text, width, indent):
        out = []
        for line in text.splitlines():
            lead = indent + " " * (len(line) - len(line.lstrip()))
            out.append(textwrap.fill(line.strip(), width, initial_indent=lead, break_on_hyphens=False,
                                     subsequent_indent=lead + ("    " if lead.strip() == "" and line[:1] == " " else "")))
        return "\n".join(out)

    def _get_help_string(self, action):
        if action.default in (None, False) or action.default is argparse.SUPPRESS:
            return action.help
        return super()._get_help_string(action)


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


def add_command(sub, name: str, *, help: str, description: str, example: str, **kwargs) -> argparse.ArgumentParser:
    """A subcommand whose --help ends with an example (every command has one)."""
    return sub.add_parser(name, help=help, description=description, formatter_class=Formatter,
                          epilog=("Examples:\n  " + "\n  ".join(example.split("\n")) if "\n" in example
                                  else f"Example: {example}"), **kwargs)


def existing(**files) -> None:
    """CliError naming the first argument whose file is missing (recording="a.rec", rig=...)."""
    for name, value in files.items():
        if value is not None and not Path(value).is_file():
            raise CliError(f"{name.replace('_', '-')}: not found: {value}")


def bundled_scene() -> Path:
    return Path(str(resources.files("mvmocap") / "data" / "sample_scene.npz"))


SCENE_FORMAT = ("a scene .npz: positions (F,K,N,3) world-frame metres, states (F,K,N); optional truth (F,N,3), "
                "standing_positions/standing_states for the body profile, sensor_positions (K,3), model")


def load_scene(path: Path) -> dict:
    if not path.is_file():
        raise CliError(f"scene file not found: {path}")
    if not zipfile.is_zipfile(path):
        raise CliError(f"{path}: not an .npz scene (a NumPy archive of arrays; see `mvmocap fuse --help`)")
    try:
        with np.load(path, allow_pickle=False) as data:
            scene = {key: data[key] for key in data.files}
    except (OSError, ValueError) as exc:
        raise CliError(f"{path}: not a readable .npz scene ({exc})") from exc
    for key in ("positions", "states"):
        if key not in scene:
            raise CliError(f"{path}: the scene has no '{key}' array (see `mvmocap fuse --help`)")
    if scene["positions"].ndim != 4 or scene["positions"].shape[-1] != 3:
        raise CliError(f"{path}: 'positions' must be (F, K, N, 3), got {scene['positions'].shape}")
    return scene


def model_of(scene: dict) -> mm.SkeletonModel:
    return mm.SkeletonModel.builtin(str(scene.get("model", "kinect_v2")))


def scene_profile(scene: dict, model, path: str | None):
    """The profile file given, else one measured from the scene's standing phase, else None."""
    if path:
        return mm.BodyProfile.load(path, model)
    if "standing_positions" in scene:
        return mm.BodyProfile.measure(scene["standing_positions"].astype(np.float64), scene["standing_states"], model)
    return None


def print_rows(title: str, rows: dict, columns: list[tuple[str, str]], width: int = 18, first: int = 12,
               digits: int = 3, corner: str = "method") -> None:
    """A table: one row per name, the columns (key, title) any row has."""
    present = [c for c in columns if any(c[0] in r for r in rows.values())]
    print(title)
    print(f"{corner:<{first}}" + "".join(f"{t:>{width}}" for _, t in present))
    for name, row in rows.items():
        print(f"{name:<{first}}" + "".join(f"{row[k]:>{width}.{digits}f}" if k in row else f"{'-':>{width}}"
                                          for k, _ in present))
