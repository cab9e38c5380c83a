"""The progress bar of the long-running commands, on stderr."""

from __future__ import annotations

import sys
from typing import Callable


def bar(label: str, quiet: bool = False, unit: str = "") -> Callable[[int, int], None]:
    """A callback (done, total) drawing `label [#####.....] done/total unit`, redrawn only when the
    bar grows, ended with a newline when done reaches total."""
    width = 30

    def draw(done: int, total: int) -> None:
        filled = width * done // max(total, 1)
        if quiet or (filled == width * (done - 1) // max(total, 1) and done < total):
            return
        print(f"\r{label:<28}[{'#' * filled}{'.' * (width - filled)}] {done}/{total}{' ' + unit if unit else ''}",
              end="", file=sys.stderr, flush=True)
        if done >= total:
            print(file=sys.stderr)

    return draw
