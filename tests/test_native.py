"""The native FMUs in hosts without Python: no libpython in their binaries, fmusim, win64 under wine64, and
rebuilt from their sources by FMPy's build tooling; and a pythonfmu FMU in a native host."""
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

import native_hosts
from cosim.participant import FmuParticipant
from fmus import specs as core_specs

ROOT = Path(__file__).resolve().parents[1]
FMU_NAMES = [s.name for s in core_specs()]
H = 1e-3


def _extract(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder


@pytest.mark.parametrize("name", FMU_NAMES)
def test_linux_binaries_link_no_python(native_dir, tmp_path, name):
    folder = _extract(native_dir / f"{name}.fmu", tmp_path)
    binary = folder / "binaries" / "linux64" / f"{name}.so"
    linked = subprocess.run(["ldd", str(binary)], capture_output=True, text=True, check=True).stdout
    assert "libpython" not in linked and "pythonfmu" not in linked
    assert (folder / "binaries" / "win64" / f"{name}.dll").exists()
    assert {"fmi2.c", "component.c", "models.c"} <= {p.name for p in (folder / "sources").iterdir()}


def _inputs_file(name: str, folder: Path, md) -> tuple[Path | None, float]:
    """An input file for fmusim and its stop time: the README's staircase for the Plant; for a controller the
    measurements and references of its own closed loop (consistent signals, as a plant would give)."""
    if name == "Plant":
        return ROOT / "examples" / "plant_input.csv", 2.4
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    if not inputs:
        return None, 2.0
    from fmus.controller import CONTROLLERS
    from hydrostudies.scenarios import Scenario
    controller = next(c.name for c in CONTROLLERS.values() if c.fmu == name)
    loop = Scenario(controller, "step", t_end=2.0, engine="core").run(record=inputs)
    path = folder / f"{name}_in.csv"
    np.savetxt(path, np.column_stack([loop.time, loop.data]), delimiter=",", header=",".join(["time"] + inputs),
               comments="")
    return path, 2.0


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmusim_runs_every_native_fmu_without_python_and_agrees_with_our_master(native_dir, tmp_path, name):
    fmu = native_dir / f"{name}.fmu"
    md = read_model_description(str(fmu))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    input_file, stop = _inputs_file(name, tmp_path, md)
    command = [str(native_hosts.fmusim()), "--interface-type", "cs", "--output-interval", repr(H), "--stop-time",
               repr(stop), "--output-file", str(tmp_path / "out.csv")]
    for variable in inputs + outputs:  # fmusim records an input as the value it applied in the step before
        command += ["--output-variable", variable]
    if input_file is not None:
        command += ["--input-file", str(input_file)]
    env = dict(os.environ, LD_DEBUG="libs")
    result = subprocess.run(command + [str(fmu)], capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "libpython" not in result.stderr  # LD_DEBUG lists every library the process loads
    theirs = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True)
    assert len(theirs) == int(round(stop / H)) + 1
    # our master's FmuParticipant, driven with the inputs fmusim applied in each step
    slave = FmuParticipant(name, fmu)
    slave.start(0.0, stop)
    vr = [p.value_reference for p in slave.output_signals()]
    rows = [slave.get_real(vr)]
    times = theirs["time"]
    for k in range(len(times) - 1):
        for variable in inputs:
            slave.set(variable, float(theirs[variable][k + 1]), times[k])
        slave.do_step(times[k], times[k + 1] - times[k])
        rows.append(slave.get_real(vr))
    slave.free_instance()
    ours = np.array(rows)
    for j, variable in enumerate(outputs):
        scale = max(np.max(np.abs(ours[:, j])), 1e-300)
        # fmusim's CSV keeps 16 digits, so the inputs read back differ from those it applied in the last
        # digit; BS2OF's observers amplify that to 1.3e-11 of its z5 (the valve observer differentiates the pressure)
        assert np.max(np.abs(ours[:, j] - theirs[variable])) <= 1e-10 * scale, variable
    assert np.ptp(ours, axis=0).max() > 0  # the outputs move


def test_win64_binary_under_wine_agrees_with_linux64(native_dir, tmp_path):
    folder = _extract(native_dir / "Plant.fmu", tmp_path / "plant")
    md = read_model_description(str(native_dir / "Plant.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = (md.guid, 1000, H, vr["i_v"], 1e-3, 2.0, [vr["y"], vr["p_L"], vr["p_A"], vr["x_v"]])
    linux = native_hosts.run_host("linux64", tmp_path, folder / "binaries" / "linux64" / "Plant.so", *args)
    windows = native_hosts.run_host("win64", tmp_path, folder / "binaries" / "win64" / "Plant.dll", *args)
    assert linux.shape == windows.shape == (1001, 5)
    assert np.ptp(linux[:, 1]) > 1e-3
    # the same arithmetic; only the C libraries' exp, log and pow (glibc's, mingw-w64's) differ in the
    # last bit on some arguments, and the aerated oil's bulk modulus calls them: 2.4e-11 measured
    np.testing.assert_allclose(windows, linux, rtol=1e-9, atol=0.0)


@pytest.mark.parametrize("name", ["Plant", "BS2"])
def test_fmpy_compile_rebuilds_the_fmu_from_its_sources_with_the_same_results(native_dir, tmp_path, name):
    rebuilt = tmp_path / f"{name}.fmu"
    shutil.copyfile(native_dir / f"{name}.fmu", rebuilt)
    with zipfile.ZipFile(native_dir / f"{name}.fmu") as src, zipfile.ZipFile(rebuilt, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    fmpy = Path(sys.executable).parent / "fmpy"
    subprocess.run([str(fmpy), "compile", str(rebuilt)], check=True, capture_output=True, timeout=600)
    with zipfile.ZipFile(rebuilt) as zf:
        assert f"binaries/linux64/{name}.so" in zf.namelist()
    from hydrostudies.scenarios import Scenario

    def run(folder):
        controller = "bs2" if name == "BS2" else "pi"
        scenario = Scenario(controller, "step", t_end=3.0, fmu_dir=folder)
        return scenario.run()
    other = tmp_path / "set"
    other.mkdir()
    for stem in ("Reference", "PI", "BS2", "Plant"):
        shutil.copyfile(native_dir / f"{stem}.fmu", other / f"{stem}.fmu")
    shutil.copyfile(rebuilt, other / f"{name}.fmu")
    assert np.array_equal(run(other).data, run(native_dir).data)


def test_a_pythonfmu_fmu_in_a_native_host_says_what_it_needs_and_runs_with_it(fmu_dir, tmp_path):
    command = [str(native_hosts.fmusim()), "--interface-type", "cs", "--output-interval", "0.001", "--stop-time",
               "0.1", "--output-file", str(tmp_path / "out.csv"), str(fmu_dir / "Plant.fmu")]
    bare = subprocess.run(command, capture_output=True, text=True, timeout=120,
                          env={k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD")})
    assert bare.returncode != 0
    assert "This is a pythonfmu FMU" in bare.stdout + bare.stderr and "native FMUs" in bare.stdout + bare.stderr
    # with the host's Python preloaded and numpy on its path (the README's command)
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    numpy_path = str(Path(np.__file__).parents[1])
    preloaded = subprocess.run(command, capture_output=True, text=True, timeout=120,
                               env=dict(os.environ, LD_PRELOAD=str(libpython), PYTHONPATH=numpy_path))
    assert preloaded.returncode == 0, preloaded.stdout + preloaded.stderr
    assert len((tmp_path / "out.csv").read_text().splitlines()) == 102
