#!/usr/bin/env bash
# Everything a fresh Debian 12 machine needs to run mvmocap from this source tree: the Debian
# packages, a virtual environment in .venv, and the package (C++ core + bindings) built and
# installed into it. Safe to run again: each step skips what is already done or rebuilds
# incrementally.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-debian-deps.sh

python=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "Creating .venv with $($python --version)"
  "$python" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
echo "Building and installing mvmocap into .venv"
.venv/bin/python -m pip install -q --disable-pip-version-check ".[test]"
.venv/bin/python -c "import mvmocap; print('mvmocap', mvmocap.__version__, 'installed in .venv')"
