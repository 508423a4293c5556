#!/usr/bin/env bash
# The FMI hosts the tests run the FMUs in, made where missing (each is kept once made):
#   wine64                  runs the win64 test host (tests/test_native.py)
#   fmusim                  the Modelica Association's native FMI host, built by ../shared/tools/fmusim/build.sh
#                           (or $HYDROSERVO_FMUSIM_SOURCES) into ~/.cache/fmusim
#   Python 3.11, 3.12, 3.13 bare environments with fmpy and numpy only, in ~/.cache/hydroservo/hosts
#                           (tests/test_hosts.py); the interpreters are the machine's (pyenv)
set -euo pipefail

log() { echo "test-hosts: $*" >&2; }
here="$(cd "$(dirname "$0")/.." && pwd)"

if [[ ! -x /usr/lib/wine/wine64 ]] && ! command -v wine64 >/dev/null 2>&1; then
    sudo=()
    [[ "$(id -u)" -ne 0 ]] && sudo=(sudo)
    log "installing wine64"
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q >&2
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends wine64 >&2
fi

built=0
for candidate in "${HYDROSERVO_FMUSIM_SOURCES:-}" "$here/../shared/tools/fmusim" /work/shared/tools/fmusim; do
    if [[ -n "$candidate" && -x "$candidate/build.sh" ]]; then
        "$candidate/build.sh" >/dev/null
        built=1
        break
    fi
done
if [[ "$built" -eq 0 ]]; then
    log "fmusim's sources were not found (set HYDROSERVO_FMUSIM_SOURCES to the folder with build.sh)"
    exit 1
fi

hosts="${XDG_CACHE_HOME:-$HOME/.cache}/hydroservo/hosts"
for version in 3.11 3.12 3.13; do
    folder="$hosts/py$version"
    [[ -f "$folder/.ready" ]] && continue
    python="$(ls -d "$HOME"/.pyenv/versions/"$version".*/bin/python"$version" 2>/dev/null | sort -V | tail -n 1)"
    [[ -n "$python" ]] || python="$(command -v "python$version" || true)"
    if [[ -z "$python" ]]; then
        log "Python $version not found"
        exit 1
    fi
    log "making a bare Python $version host (fmpy, numpy)"
    rm -rf "$folder"
    "$python" -m venv "$folder"
    "$folder/bin/python" -m pip install -q fmpy numpy 2>&1 | grep -v "^WARNING: Location" >&2 || true
    "$folder/bin/python" -c "import fmpy, numpy" && touch "$folder/.ready"
done
