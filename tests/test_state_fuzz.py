"""Forged serialised states: every word of a state's data at its extremes and random bit flips, the checksum
written anew each time, against every FMU of both sets in a host of plain C (tests/hosts/state_fuzz.c).

Every forged state is refused with fmi2Error and a message, or taken and stepped to finite outputs; none
crashes the FMU or keeps it busy (tools/sanitizers.sh runs the same under AddressSanitizer and
UndefinedBehaviorSanitizer).
"""
import os
import subprocess
import zipfile

import pytest
from fmpy import read_model_description

import native_hosts
from fmus import specs

# the fuzz host is a module fixture: each test worker compiles it once (0.4 s), and the module's 10 s of cases
# spread over both

MODELS = [s.name for s in specs()]


@pytest.fixture(scope="module")
def fuzz(tmp_path_factory):
    return native_hosts.state_fuzz(tmp_path_factory.mktemp("fuzz"))


#: the native set: every word at its extremes and 2000 flips; the pythonfmu set (the same core and checks behind
#: pythonfmu's glue and the status shim, each case some milliseconds): 400 flips
@pytest.mark.parametrize("kind,flips,words", [("native", 2000, 1), ("python", 400, 0)])
@pytest.mark.parametrize("model", MODELS)
def test_a_forged_state_is_refused_by_name_or_runs(built, fuzz, tmp_path, kind, flips, words, model):
    fmu = built[kind] / f"{model}.fmu"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path)
    env = dict(os.environ, **native_hosts.python_host_environment()) if kind == "python" else None
    result = subprocess.run([str(fuzz), str(tmp_path / "binaries" / "linux64" / f"{model}.so"), model,
                             read_model_description(str(fmu)).guid, str(flips), str(words)], capture_output=True,
                            text=True,
                            timeout=240, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    forged, refused, taken = (int(result.stdout.split()[i]) for i in (1, 4, 6))
    assert forged >= 400 and refused > 0 and refused + taken == forged
