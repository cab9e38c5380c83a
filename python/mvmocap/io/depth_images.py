"""Depth images from files, and the pinhole intrinsics given on the command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

__all__ = ["parse_intrinsics", "read_depth_image"]


def parse_intrinsics(text: str | None):
    """'fx,fy,cx,cy' (pixels, as --intrinsics takes them) as a tuple; None for None."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or values[0] <= 0 or values[1] <= 0:
        raise ValueError(f"--intrinsics: expected fx,fy,cx,cy in pixels (fx, fy > 0), got {text!r}")
    return tuple(values)


def read_depth_image(path) -> np.ndarray:
    """A 16-bit depth image (PNG or TIFF, millimetres) as (H, W) uint16."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"depth image not found: {path}")
    try:
        with Image.open(path) as im:
            depth = np.array(im)
    except OSError as exc:
        raise ValueError(f"{path}: not a readable image ({exc})") from exc
    if depth.ndim != 2 or depth.dtype not in (np.uint16, np.int32, np.uint32, np.int16):
        raise ValueError(f"{path}: expected a single-channel 16-bit depth image in millimetres, got "
                         f"{depth.dtype} {depth.shape}")
    if depth.min() < 0 or depth.max() > 65535:
        raise ValueError(f"{path}: depth values outside 0..65535 mm")
    return depth.astype(np.uint16)


