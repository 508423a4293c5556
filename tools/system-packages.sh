#!/usr/bin/env bash
# The system packages the build and the tests need (Debian 12), installed where missing:
#   gcc-mingw-w64-x86-64  cross-compiles the FMUs' win64 binaries
#   libtbb12              the library the ecospy wheel (an SSP host of the tests) links
# A C compiler and the Python headers are assumed (they come with a Python development machine).
set -euo pipefail

missing=()
command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 || missing+=(gcc-mingw-w64-x86-64)
ldconfig -p 2>/dev/null | grep -q "libtbb.so.12 " || missing+=(libtbb12)
if [[ ${#missing[@]} -gt 0 ]]; then
    sudo=()
    [[ "$(id -u)" -ne 0 ]] && sudo=(sudo)
    echo "system-packages: installing ${missing[*]}" >&2
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q >&2
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}" >&2
fi
