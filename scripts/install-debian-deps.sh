#!/usr/bin/env bash
# Installs the Debian 12 packages mvmocap builds against; with --test also those only the tests
# use (Chromium for the web viewer test, Blender for the BVH import test, clang and its sanitizer
# runtime for the fuzzers, mingw-w64 and wine to build the C sender and mvmocap-sensor for Windows
# and run them).
# Idempotent: does nothing when all are present. Needs root (or sudo).
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  python3 python3-venv python3-dev python3-pip
  libeigen3-dev libpcl-dev libopenni2-dev openni2-utils
  nlohmann-json3-dev libgtest-dev libssl-dev
)
case "${1:-}" in
  --test) packages+=(chromium blender clang libclang-rt-14-dev gcc-mingw-w64-x86-64 g++-mingw-w64-x86-64 wine wine64) ;;
  "") ;;
  *) echo "usage: $0 [--test]" >&2; exit 2 ;;
esac

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "Debian packages: all ${#packages[@]} present"
  exit 0
fi

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
echo "Debian packages: installing ${missing[*]}"
$sudo apt-get update -q
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
