"""The FMUs in other FMI tools: the SSP packages, libcosim and FMPy's SSP runner against our master.

libcosim and fmpy.ssp both couple the FMUs the Jacobi way (every FMU steps on the values of
the previous communication point), so they are compared with our master's ``"jacobi"`` scheme.
Both FMU sets run in both tools.
"""
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd

from cosim.master import connect_by_name
from cosim.peers import run_ecos, run_fmpy_ssp, run_libcosim
from fmus.controller import CONTROLLERS
from hydrostudies.scenarios import Scenario

T_END = 5.0
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
#: libcosim cannot set Enumeration parameters (it ignores the variables: libcosim issue #246), so of the
#: Reference's shapes it runs the default, the sine; FMPy's runner runs both (below)
LIBCOSIM_LOOPS = [(c, "sine") for c in CONTROLLERS]
SETS = {"python": "ssp", "native": "ssp-native"}


def _signals(controller):
    return ["Plant.y", "Plant.p_L", f"{CONTROLLERS[controller].fmu}.i_v"]


def _relative(a, b):
    """max |a - b| over max |a|."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


@pytest.mark.parametrize("kind", SETS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_ssp_package_holds_the_loop_wired_by_name(built, kind, controller):
    stem = CONTROLLERS[controller].fmu
    path = built[SETS[kind]] / f"HydraulicServo_{stem}.ssp"
    ssd = read_ssd(str(path), validate=True)
    components = {c.name: c for c in ssd.system.elements}
    assert set(components) == {"Reference", stem, "Plant"}
    wired = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    signatures = []
    for name in ("Reference", stem, "Plant"):
        md = read_model_description(str(built[kind] / f"{name}.fmu"))
        signatures.append((name, [v.name for v in md.modelVariables if v.causality == "output"],
                           [v.name for v in md.modelVariables if v.causality == "input"]))
    expected, _ = connect_by_name(signatures)
    assert wired == set(expected) and len(wired) >= 3
    bound = {p.name: p.value for b in components[stem].parameterBindings for s in b.parameterValues
             for p in s.parameters}
    assert not bound  # the default scenario changes nothing of the controller (its T_s is its start value)
    with zipfile.ZipFile(path) as zf:  # fmpy's reader skips the DefaultExperiment
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
        assert {f"resources/{n}.fmu" for n in components} <= set(zf.namelist())
    experiment = root.find("ssd:DefaultExperiment", NS)
    assert float(experiment.get("stopTime")) == 20.0
    step = experiment.find(".//osp:FixedStepAlgorithm", NS)
    assert float(step.get("baseStepSize")) == 1e-3


@pytest.fixture(scope="module")
def ssp_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("ssp")


@pytest.mark.parametrize("kind", SETS)
@pytest.mark.parametrize("controller,reference", LIBCOSIM_LOOPS)
def test_libcosim_reproduces_the_jacobi_master(built, ssp_dir, kind, controller, reference, record_property):
    scenario = Scenario(controller, reference, t_end=T_END, scheme="jacobi", fmu_dir=built[kind])
    ssp = scenario.write_ssp(ssp_dir / f"{kind}_{controller}_{reference}.ssp")
    ours = scenario.run()
    peer = run_libcosim(ssp, T_END, scenario.step_size, _signals(controller))
    np.testing.assert_array_equal(peer["time"], ours.time[:len(peer["time"])])
    assert len(peer["time"]) >= len(ours.time) - 1
    for signal in _signals(controller):
        n = len(peer[signal])
        np.testing.assert_array_equal(ours[signal][:n], peer[signal], err_msg=signal)
    # the scheme matters: Gauss-Seidel has no one-sample delay in the loop
    gauss_seidel = Scenario(controller, reference, t_end=T_END, fmu_dir=built[kind]).run()
    differences = {s: _relative(gauss_seidel[s], ours[s]) for s in _signals(controller)}
    record_property("gauss_seidel_vs_jacobi", differences)
    assert differences["Plant.y"] > 1e-5


def test_libcosim_ignores_enumeration_parameters(built):
    """The limitation behind LIBCOSIM_LOOPS: when libcosim learns enumerations, run the step there too."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(built["ssp-native"] / "HydraulicServo_PI.ssp"), step_size=10 ** 6)
    reference = next(s.index for s in execution.slave_infos() if s.name == b"Reference")
    names = {v.name.decode() for v in execution.slave_variables(reference)}
    assert "amplitude" in names and "shape" not in names


@pytest.mark.parametrize("kind", SETS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_fmpy_ssp_reproduces_the_master_exactly_on_a_binary_step(built, ssp_dir, kind, controller):
    # With h = 2^-9 s fmpy's running sum t += h is exact, and the step scenario starts with every
    # connected signal at 0, which is where fmpy starts its connectors: the runs must agree to the bit.
    h = 2.0 ** -9
    scenario = Scenario(controller, "step", t_end=T_END, step_size=h, scheme="jacobi", fmu_dir=built[kind])
    ssp = scenario.write_ssp(ssp_dir / f"{kind}_{controller}_binary.ssp")
    ours = scenario.run()
    peer = run_fmpy_ssp(ssp, T_END, h, _signals(controller))
    np.testing.assert_array_equal(peer["time"], ours.time)
    for signal in _signals(controller):
        np.testing.assert_array_equal(peer[signal][1:], ours[signal][1:], err_msg=signal)


def test_fmpy_ssp_on_the_default_sine_differs_only_by_its_clock(fmu_dir, ssp_dir):
    # On the 1 ms grid fmpy's clock t += 0.001 drifts from k * 0.001 by rounding, and it starts the
    # reference derivatives at 0; the PI loop reads y_r and y only, which start at 0, so only the
    # rounding of the reference time is left.
    scenario = Scenario("pi", "sine", t_end=T_END, scheme="jacobi", fmu_dir=fmu_dir)
    ssp = scenario.write_ssp(ssp_dir / "pi_sine_fmpy.ssp")
    ours = scenario.run()
    peer = run_fmpy_ssp(ssp, T_END, scenario.step_size, _signals("pi"))
    assert np.max(np.abs(peer["time"] - ours.time)) < 1e-12
    for signal in _signals("pi"):
        rel = _relative(ours[signal][1:], peer[signal][1:])
        assert rel < 1e-9, (signal, rel)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_ecos_runs_the_packages_as_our_jacobi_master_for_20_s_and_agrees_in_what_its_clock_allows(built, controller):
    """ecos couples the Jacobi way too, but counts its time in floating point (t += h): its communication points
    lie up to 4e-15 s off k h, so the Reference's y_r differs from ours in its last bits (1e-11 of its peak over
    20 s).  The loop carries that as rounding until the Plant's adaptive integrator, given inputs a bit apart,
    takes a step of another size (between 2 and 8 s on the sine); from there the trajectories
    differ at 1e-7 to 1e-5 of their peaks, and BS2's and BS2OF's commands, which switch between their branches
    sample by sample, by up to their peaks.  What the run is judged by agrees: the largest tracking error to
    1e-9, the RMS error to 1e-2 (docs/tools.md)."""
    signals = ["Reference.y_r", *_signals(controller)]
    ours = Scenario(controller, "sine", t_end=20.0, scheme="jacobi", fmu_dir=built["native"]).run(
        record=[s.split(".")[1] for s in signals])
    theirs = run_ecos(built["ssp-native"] / f"HydraulicServo_{CONTROLLERS[controller].fmu}.ssp", 20.0, 1e-3,
                      signals)
    assert np.max(np.abs(theirs["time"] - ours.time)) < 1e-12
    assert _relative(ours["y_r"], theirs["Reference.y_r"]) < 1e-10
    first = slice(0, 2001)  # 2 s: before the integrator's steps part
    for s in signals:
        assert _relative(ours[s.split(".")[1]][first], theirs[s][first]) < 1e-9, s
    error, peer_error = ours["y_r"] - ours["y"], theirs["Reference.y_r"] - theirs["Plant.y"]
    assert abs(np.max(np.abs(peer_error)) / np.max(np.abs(error)) - 1) < 1e-9
    assert abs(np.sqrt(np.mean(peer_error ** 2)) / np.sqrt(np.mean(error ** 2)) - 1) < 1e-2


@pytest.mark.parametrize("controller", ["pi", "bs2of"])
def test_ecos_runs_the_pythonfmu_packages_as_our_jacobi_master(built, controller):
    """The pythonfmu set's packages: the same core, so the same agreement; 2 s, before the integrator's steps part."""
    signals = _signals(controller)
    ours = Scenario(controller, "sine", t_end=2.0, scheme="jacobi", fmu_dir=built["python"]).run(
        record=[s.split(".")[1] for s in signals])
    theirs = run_ecos(built["ssp"] / f"HydraulicServo_{CONTROLLERS[controller].fmu}.ssp", 2.0, 1e-3, signals)
    for s in signals:
        assert _relative(ours[s.split(".")[1]], theirs[s]) < 1e-9, s
