#!/usr/bin/env bash
# Everything a fresh Debian 12 machine needs to run mvmocap from this source tree: the Debian
# packages, a virtual environment in .venv, and the package (C++ core + bindings) built and
# installed into it with what the demo needs (the plots). With --test: also the test-only Debian
# packages and Python packages (scripts/test.sh runs the tests). Safe to run again: each step
# skips what is already done or rebuilds incrementally.
set -euo pipefail
cd "$(dirname "$0")/.."

extra=plots
case "${1:-}" in
  --test) extra=test ;;
  "") ;;
  -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
  *) echo "usage: $0 [--test]" >&2; exit 2 ;;
esac

bash scripts/install-debian-deps.sh ${1:+"$1"}

python=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "Creating .venv with $($python --version)"
  "$python" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
echo "Building mvmocap's wheel (build/wheels) and installing it with mvmocap[$extra] into .venv"
rm -f build/wheels/mvmocap-*.whl
.venv/bin/python -m pip wheel -q --disable-pip-version-check --no-deps -w build/wheels .
wheel=$(echo build/wheels/mvmocap-*.whl)
.venv/bin/python -m pip install -q --disable-pip-version-check --force-reinstall --no-deps "$wheel"
.venv/bin/python -m pip install -q --disable-pip-version-check "$wheel[$extra]"
.venv/bin/python -c "import mvmocap; print('mvmocap', mvmocap.__version__, 'installed in .venv')"
