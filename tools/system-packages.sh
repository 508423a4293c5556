#!/usr/bin/env bash
# The system packages the build needs (Debian 12), installed where missing:
#   gcc-mingw-w64-x86-64  cross-compiles the FMUs' win64 binaries
# A C compiler and the Python headers are assumed (they come with a Python development machine).
set -euo pipefail

if ! command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1; then
    sudo=()
    [[ "$(id -u)" -ne 0 ]] && sudo=(sudo)
    echo "system-packages: installing gcc-mingw-w64-x86-64" >&2
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q >&2
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
        gcc-mingw-w64-x86-64 >&2
fi
