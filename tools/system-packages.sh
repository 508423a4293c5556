#!/usr/bin/env bash
# The system packages the project builds and tests with (Debian 12), installed where missing:
#   gcc-mingw-w64-x86-64  cross-compiles the FMUs' win64 binaries
#   wine64                runs the win64 test host (tests/test_native.py)
# and fmusim, the Modelica Association's FMI host, built by ../shared/tools/fmusim/build.sh
# (or $HYDROSERVO_FMUSIM_SOURCES) into ~/.cache/fmusim: the native host of the tests.
# A C compiler and the Python headers are assumed (they come with a Python development machine).
set -euo pipefail

log() { echo "system-packages: $*" >&2; }

packages=()
command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 || packages+=(gcc-mingw-w64-x86-64)
[[ -x /usr/lib/wine/wine64 ]] || command -v wine64 >/dev/null 2>&1 || packages+=(wine64)
if [[ ${#packages[@]} -gt 0 ]]; then
    sudo=()
    [[ "$(id -u)" -ne 0 ]] && sudo=(sudo)
    log "installing ${packages[*]}"
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q >&2
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${packages[@]}" >&2
fi

here="$(cd "$(dirname "$0")/.." && pwd)"
for candidate in "${HYDROSERVO_FMUSIM_SOURCES:-}" "$here/../shared/tools/fmusim" /work/shared/tools/fmusim; do
    if [[ -n "$candidate" && -x "$candidate/build.sh" ]]; then
        "$candidate/build.sh" >/dev/null
        exit 0
    fi
done
log "fmusim's sources were not found (set HYDROSERVO_FMUSIM_SOURCES to the folder with build.sh)"
exit 1
