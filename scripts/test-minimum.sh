#!/usr/bin/env bash
# The oldest supported versions, once: a virtual environment (.venv-minimum) of the oldest version
# of every dependency pyproject.toml allows (scripts/minimum-versions.txt, as constraints), with the
# wheel scripts/bootstrap.sh built, then the fast tests in it. Run scripts/bootstrap.sh --test first.
set -euo pipefail
cd "$(dirname "$0")/.."

wheel=$(echo build/wheels/mvmocap-*.whl)
[ -f "$wheel" ] || { echo "test-minimum.sh: no wheel in build/wheels (run scripts/bootstrap.sh --test)" >&2; exit 2; }
python=${PYTHON:-python3}
[ -x .venv-minimum/bin/python ] || "$python" -m venv .venv-minimum
.venv-minimum/bin/python -m pip install -q --disable-pip-version-check --force-reinstall --no-deps "$wheel"
# The test extra without the viewer's (see minimum-versions.txt), each at its oldest.
.venv-minimum/bin/python -m pip install -q --disable-pip-version-check -c scripts/minimum-versions.txt \
  "$wheel[plots,streams,batch]" pytest hypothesis playwright bvhio pybind11-stubgen==3.0.0 \
  "pyk4a-bundle; sys_platform == 'linux' and platform_machine == 'x86_64'"
# Every pinned version is the one installed (a floor nobody installed would test nothing).
.venv-minimum/bin/python - <<'PY'
from importlib.metadata import version
pins = [line.split("==") for line in open("scripts/minimum-versions.txt") if "==" in line and not line.startswith("#")]
wrong = [f"{name} {version(name)} (pinned {pin.strip()})" for name, pin in pins if version(name) != pin.strip()]
if wrong:
    raise SystemExit("test-minimum.sh: not the minimum versions: " + ", ".join(wrong))
print(f"the oldest supported versions of {len(pins)} dependencies installed in .venv-minimum")
PY
.venv-minimum/bin/python -m pytest -q -m "not slow" -p no:cacheprovider --ignore tests/python/test_viewer.py \
  --deselect tests/python/test_packaging.py::test_every_extra_module_is_in_pyproject
