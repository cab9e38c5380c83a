"""Writes python/mvmocap/_core.pyi, the type stubs of the compiled core, with pybind11-stubgen from
the installed module; --check only compares and exits 1 (with the difference) when they differ.

Run after changing the bindings: .venv/bin/python scripts/generate_stubs.py
"""

from __future__ import annotations

import argparse
import difflib
import subprocess
import sys
import tempfile
from pathlib import Path

STUB = Path(__file__).resolve().parents[1] / "python" / "mvmocap" / "_core.pyi"


def generate() -> str:
    with tempfile.TemporaryDirectory() as out:
        run = subprocess.run([sys.executable, "-m", "pybind11_stubgen", "mvmocap._core", "--exit-code",
                              "--numpy-array-use-type-var", "-o", out], capture_output=True, text=True)
        if run.returncode != 0:
            raise SystemExit(f"pybind11-stubgen failed on mvmocap._core:\n{run.stdout}{run.stderr}")
        return (Path(out) / "mvmocap" / "_core.pyi").read_text()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog="Example: .venv/bin/python scripts/generate_stubs.py --check")
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 when the checked-in stubs differ")
    args = parser.parse_args()
    stubs = generate()
    if args.check:
        have = STUB.read_text() if STUB.exists() else ""
        if have == stubs:
            return 0
        sys.stdout.writelines(difflib.unified_diff(have.splitlines(True), stubs.splitlines(True),
                                                   str(STUB), "generated", n=1))
        print(f"\n{STUB} differs from the generated stubs: run scripts/generate_stubs.py", file=sys.stderr)
        return 1
    STUB.write_text(stubs)
    print(f"wrote {STUB}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
