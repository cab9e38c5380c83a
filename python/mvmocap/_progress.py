"""The progress bar of the long-running commands, on stderr."""

from __future__ import annotations

import sys
import time
from typing import Callable


def bar(label: str, quiet: bool = False, unit: str = "") -> Callable[..., None]:
    """A callback (done, total, note="") drawing `label [#####.....] done/total unit note`, redrawn
    when the bar grows or, for a changing note, at most 4 times a second; ended with a newline when
    done reaches total."""
    width = 30
    last = [0.0, 0]  # when, and how long the line was

    def draw(done: int, total: int, note: str = "") -> None:
        filled = width * done // max(total, 1)
        grew = filled != width * (done - 1) // max(total, 1)
        due = bool(note) and time.monotonic() - last[0] >= 0.25
        if quiet or not (grew or due or done >= total):
            return
        line = (f"{label:<28}[{'#' * filled}{'.' * (width - filled)}] {done}/{total}{' ' + unit if unit else ''}"
                f"{'  ' + note if note else ''}")
        print(f"\r{line:<{last[1]}}", end="", file=sys.stderr, flush=True)  # padded over a longer last line
        last[:] = time.monotonic(), len(line)
        if done >= total:
            print(file=sys.stderr)

    return draw
