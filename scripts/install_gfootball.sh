#!/bin/sh
# Install the real Google Research Football (gfootball 2.10.2) into a Python environment:
#     sh scripts/install_gfootball.sh [PYTHON]        (PYTHON defaults to `python`)
#
# GRF is a C++ game engine built from source by pip, and its build needs Debian packages that no
# pip extra can bring, so it has this script; the tests that play the real GRF run it (through
# tests/envs/football/conftest.py) and fail when it fails.
#
# Quick and idempotent: when PYTHON already imports gfootball and gym 0.25.2, it does nothing.
# Otherwise it
#   1. installs the engine's build packages with apt-get, as root, when any is missing (running
#      `apt-get update` first when the package lists hold no candidate);
#   2. installs the build's own Python needs (psutil, setuptools, wheel) into PYTHON, whose
#      directory leads PATH so the engine's build script finds psutil under `python3`;
#   3. builds gfootball 2.10.2 with pip without build isolation (about 10 minutes on 2 cores the
#      first time; pip keeps the wheel in its cache, so later environments install it in seconds);
#   4. installs six and gym 0.25.2 (gym 0.26 changed reset's signature, which gfootball calls).
set -eu

PY="${1:-python}"
PACKAGES="cmake build-essential libgl1-mesa-dev libsdl2-dev libsdl2-image-dev libsdl2-ttf-dev \
libsdl2-gfx-dev libboost-all-dev libdirectfb-dev libst-dev mesa-utils xvfb"
GFOOTBALL="gfootball==2.10.2"
GYM="gym==0.25.2"

if "$PY" -c "import gfootball.env, gym, six; assert gym.__version__ == '0.25.2'" >/dev/null 2>&1; then
    exit 0
fi

missing=""
for package in $PACKAGES; do
    if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
        missing="$missing $package"
    fi
done
if [ -n "$missing" ]; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "gfootball's build needs these system packages:$missing. Install them as root:" >&2
        echo "    sudo apt-get update && sudo apt-get install -y --no-install-recommends$missing" >&2
        echo "then run this script again." >&2
        exit 1
    fi
    if ! command -v apt-get >/dev/null 2>&1; then
        echo "gfootball's build needs:$missing; this system has no apt-get, install their equivalents." >&2
        exit 1
    fi
    export DEBIAN_FRONTEND=noninteractive
    first=$(echo "$missing" | awk '{print $1}')
    if ! apt-cache policy "$first" 2>/dev/null | grep -q 'Candidate: [0-9]'; then
        apt-get update -q
    fi
    # shellcheck disable=SC2086
    apt-get install -y -q --no-install-recommends $missing
fi

bindir=$(dirname "$("$PY" -c 'import sys; print(sys.executable)')")
PATH="$bindir:$PATH"
export PATH
"$PY" -m pip install --quiet psutil setuptools wheel
"$PY" -m pip install --quiet --no-build-isolation "$GFOOTBALL"
"$PY" -m pip install --quiet six "$GYM"
"$PY" -c "import gfootball.env, gym; assert gym.__version__ == '0.25.2'"
