"""Hand-picked corresponding points between two sensors' views, from JSON or CSV."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

__all__ = ["read_pairs"]


def read_pairs(path) -> tuple[np.ndarray, np.ndarray]:
    """Hand-picked corresponding points: JSON {"pairs": [{"reference": [x,y,z], "sensor": [x,y,z]}, ...]}
    or CSV with columns ref_x,ref_y,ref_z,sensor_x,sensor_y,sensor_z. Returns (reference, sensor)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"pairs file not found: {path}")
    rows = []
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(path.read_text())
            rows = [list(p["reference"]) + list(p["sensor"]) for p in doc["pairs"]]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: expected {{\"pairs\": [{{\"reference\": [x,y,z], \"sensor\": [x,y,z]}}, ...]}}"
                             f" ({exc})") from exc
    else:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            want = ["ref_x", "ref_y", "ref_z", "sensor_x", "sensor_y", "sensor_z"]
            if reader.fieldnames is None or any(c not in reader.fieldnames for c in want):
                raise ValueError(f"{path}: the CSV needs the columns {','.join(want)}")
            try:
                rows = [[float(r[c]) for c in want] for r in reader]
            except ValueError as exc:
                raise ValueError(f"{path}: {exc}") from exc
    a = np.array(rows, dtype=float).reshape(-1, 6)
    if len(a) < 3:
        raise ValueError(f"{path}: {len(a)} pairs; a rigid fit needs at least 3")
    return a[:, :3], a[:, 3:]


