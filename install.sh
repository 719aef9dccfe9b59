#!/usr/bin/env bash
# Install slosh-verify and what its methods need on a fresh Debian machine:
# OpenFOAM v1912 (interFoam, the VOF method) and Chromium (the report check) from
# Debian's packages, then the Python package with its test and rendering extras.
set -euo pipefail
cd "$(dirname "$0")"
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    if ! command -v interFoam >/dev/null 2>&1 || ! command -v chromium >/dev/null 2>&1; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq openfoam chromium >/dev/null
    fi
else
    echo "install.sh: not root or no apt-get: skipping OpenFOAM/Chromium (VOF runs and the browser check need them)" >&2
fi
python3 -m pip install -q -e ".[all]"
