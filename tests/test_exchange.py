"""The Plant's Model Exchange interface (FMI 2 in the native Plant.fmu beside co-simulation, and FMI 3): run by
fmusim's and FMPy's CVODE and by our master's ExchangeParticipant, in agreement with the co-simulation Plant;
directional derivatives against finite differences; event indicators where the equations switch; the domain's
ends; misuse refused by name."""
import ctypes
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave

import native_hosts
from cosim.exchange import ExchangeParticipant
from cosim.master import CoSimulation
from cosim.participant import FmuParticipant
from fmus.plant import PLANT, STRUCTURE

ROOT = Path(__file__).resolve().parents[1]
INPUT = ROOT / "examples" / "plant_input.csv"
SIGNALS = ("y", "v", "p_L", "x_v", "p_A", "p_B")
#: the stated agreement of a Model Exchange run at rtol 1e-8 with the co-simulation Plant at rtol 1e-10, relative
#: to each signal's largest magnitude (measured: 3.4e-7 under the example input; the default co-simulation run,
#: rtol 1e-6, is 2.5e-6 from it)
AGREEMENT = 1e-6
#: fmusim's CVODE at a tolerance where its run is the equations' solution: at 1e-8 and 1e-9 its path through the kink
#: near 1.41 s (after the input's step at 1.2 s) is off the reference by 3e-7 to 4e-6 and 3e-5, and moves with the
#: last bits of the right-hand side (measured 2026-12-20 on two builds that differ in those bits only); at 1e-11 it is
#: 1e-9 and 8e-9 from it, at 1e-12 3e-10
FMUSIM_TOLERANCE, FMUSIM_AGREEMENT = "1e-11", 1e-7


@pytest.fixture(scope="module")
def sets(built) -> dict:
    return {2: built["native"], 3: built["fmi3"]}


def _fmusim(fmu: Path, out: Path, interface: str, *extra) -> np.ndarray:
    command = [str(native_hosts.fmusim()), "--interface-type", interface, "--stop-time", "2.4", "--output-interval",
               "0.001", "--input-file", str(INPUT), "--output-file", str(out), *extra, str(fmu)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    table = np.genfromtxt(out, delimiter=",", names=True)
    last = np.r_[table["time"][1:] != table["time"][:-1], True]  # an event repeats its time: keep the row after it
    return table[last]


@pytest.fixture(scope="module")
def reference(sets, tmp_path_factory) -> np.ndarray:
    """The co-simulation Plant at rtol 1e-10 under the example input, in fmusim."""
    folder = tmp_path_factory.mktemp("reference")
    return _fmusim(sets[2] / "Plant.fmu", folder / "cs.csv", "cs", "--start-value", "rtol", "1e-10")


def _deviation(run, reference) -> dict:
    return {n: np.max(np.abs(np.interp(reference["time"], run["time"], run[n]) - reference[n]))
            / np.max(np.abs(reference[n])) for n in SIGNALS}


@pytest.mark.parametrize("version", [2, 3])
def test_fmusim_cvode_runs_the_model_exchange_plant_as_the_co_simulation_plant_runs(sets, reference, tmp_path,
                                                                                    version):
    me = _fmusim(sets[version] / "Plant.fmu", tmp_path / "me.csv", "me", "--solver", "cvode", "--tolerance",
                 FMUSIM_TOLERANCE)
    assert np.ptp(me["y"]) > 0.05  # the staircase moves the piston by centimetres
    deviation = _deviation(me, reference)
    assert max(deviation.values()) < FMUSIM_AGREEMENT, deviation
    # closer than the default co-simulation run (rtol 1e-6)
    cs = _fmusim(sets[version] / "Plant.fmu", tmp_path / "cs.csv", "cs")
    assert max(deviation.values()) < max(_deviation(cs, reference).values()) < 5e-6


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_cvode_runs_the_model_exchange_plant(sets, reference, version):
    table = np.genfromtxt(INPUT, delimiter=",", names=True)
    inputs = np.array([tuple(row) for row in table], dtype=[("time", float), ("i_v", float), ("F_ext", float)])
    run = simulate_fmu(str(sets[version] / "Plant.fmu"), fmi_type="ModelExchange", stop_time=2.4,
                       output_interval=1e-3, relative_tolerance=1e-8, input=inputs, output=list(SIGNALS))
    last = np.r_[run["time"][1:] != run["time"][:-1], True]
    deviation = _deviation(run[last], reference)
    assert max(deviation.values()) < AGREEMENT, deviation


@pytest.mark.parametrize("controller", ["BS2", "BS2OF"])
def test_our_master_runs_the_model_exchange_plant_in_the_closed_loop(sets, controller):
    from hydrostudies.scenarios import REFERENCES
    h = 1e-3
    parameters = {"Reference": dict(REFERENCES["sine"]), controller: {"T_s": h}}

    def loop(plant):
        participants = [FmuParticipant("Reference", sets[2] / "Reference.fmu", parameters["Reference"]),
                        FmuParticipant(controller, sets[3] / f"{controller}.fmu", parameters[controller]), plant]
        return CoSimulation(participants, h).run(0.6)
    cs = loop(FmuParticipant("Plant", sets[2] / "Plant.fmu", {"rtol": 1e-10}))
    me2 = loop(ExchangeParticipant("Plant", sets[2] / "Plant.fmu", rtol=1e-8))
    me3 = loop(ExchangeParticipant("Plant", sets[3] / "Plant.fmu", rtol=1e-8))
    assert np.array_equal(me2.data, me3.data)  # one core behind both versions
    # the loop feeds the plant's error back: up to 3.0e-6 measured (BS2OF's command; BS2's spool opening 2.3e-6)
    for name in ("y", "p_L", "x_v", "i_v"):
        scale = np.max(np.abs(cs[name]))
        assert scale > 0 and np.max(np.abs(me2[name] - cs[name])) < 5 * AGREEMENT * scale, name


class _Plant:
    """An FMI 2 Plant instance through fmpy, initialised, with the value references by name."""

    def __init__(self, fmu: Path, tmp_path: Path, kind=FMU2Model, **parameters):
        folder = tmp_path / f"plant-{kind.__name__}"
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(folder)
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.fmu = kind(guid=self.md.guid, unzipDirectory=str(folder), modelIdentifier="Plant", instanceName="p")
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, name, status, category, message: self.messages.append(message.decode()))
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
        from fmpy import calloc, free
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu.instantiate(callbacks=self.callbacks)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in parameters.items():
            if isinstance(value, str):
                items = {i.name: int(i.value) for i in next(v for v in self.md.modelVariables
                                                             if v.name == name).declaredType.items}
                self.fmu.setInteger([self.vr[name]], [items[value]])
            else:
                self.fmu.setReal([self.vr[name]], [value])
        self.fmu.exitInitializationMode()

    def set_states(self, x):
        x = np.ascontiguousarray(x, dtype=float)
        assert self.call("fmi2SetContinuousStates", x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 7) == 0

    def derivatives(self) -> np.ndarray:
        dx = np.zeros(7)
        assert self.call("fmi2GetDerivatives", dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 7) == 0, \
            self.last()
        return dx

    def indicators(self) -> np.ndarray:
        z = np.zeros(self.md.numberOfEventIndicators)
        assert self.call("fmi2GetEventIndicators", z.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), len(z)) == 0
        return z

    def call(self, name, *args):
        f = getattr(self.fmu.dll, name)
        f.restype = ctypes.c_int
        return f(ctypes.c_void_p(self.fmu.component), *args)

    def last(self) -> str:
        return self.messages[-1] if self.messages else ""


def _moved_state() -> np.ndarray:
    """A state away from rest: spool open, piston moving, chambers apart, bristles bent."""
    return np.array([2e-3, 0.05, 5.2e6, 2.9e6, 1.2e-4, 0.02, 3e-6])


def _directional(plant: _Plant, unknown, known, seed) -> np.ndarray:
    out = np.zeros(len(unknown))
    u = (ctypes.c_uint32 * len(unknown))(*[plant.vr[n] for n in unknown])
    k = (ctypes.c_uint32 * len(known))(*[plant.vr[n] for n in known])
    f = plant.fmu.dll.fmi2GetDirectionalDerivative
    f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t,
                  ctypes.c_void_p, ctypes.c_void_p]
    f.restype = ctypes.c_int
    status = f(plant.fmu.component, u, len(unknown), k, len(known), np.ascontiguousarray(seed).ctypes.data,
               out.ctypes.data)
    assert status == 0, plant.last()
    return out


@pytest.mark.parametrize("variant", [{}, {"hydraulics": "load_pressure", "friction": "linear"},
                                     {"valve": "proportional", "hydraulics": "two_chamber"}])
def test_directional_derivatives_are_the_equations_jacobian_by_finite_differences(sets, tmp_path, variant):
    plant = _Plant(sets[2] / "Plant.fmu", tmp_path, **variant)
    plant.fmu.enterContinuousTimeMode()
    states = [s for s, _ in PLANT.exchange.states]
    derivatives = [d for _, d in PLANT.exchange.states]
    outputs = ["y", "p_L", "x_v", "Q_A", "beta_A", "F_fric", "p_L_m"]
    x0 = _moved_state()
    if variant.get("hydraulics") == "load_pressure":
        x0[2:4] = (1.2e6, 0.0)
    u0 = {"i_v": 4e-4, "F_ext": 150.0}
    plant.fmu.setReal([plant.vr["i_v"], plant.vr["F_ext"]], list(u0.values()))

    def values(x, u):
        plant.set_states(x)
        plant.fmu.setReal([plant.vr["i_v"], plant.vr["F_ext"]], [u["i_v"], u["F_ext"]])
        dx = plant.derivatives()
        return np.concatenate([dx, plant.fmu.getReal([plant.vr[o] for o in outputs])])
    scale = np.array([1e-2, 1e-1, 1e6, 1e6, 1e-3, 1e-1, 1e-5])
    knowns = states + ["i_v", "F_ext"]
    for j, known in enumerate(knowns):
        step = 1e-6 * (scale[j] if j < 7 else (1e-3 if known == "i_v" else 100.0))
        up, down = x0.copy(), x0.copy()
        uu, ud = dict(u0), dict(u0)
        if j < 7:
            up[j] += step
            down[j] -= step
        else:
            uu[known] += step
            ud[known] -= step
        fd = (values(up, uu) - values(down, ud)) / (2 * step)
        plant.set_states(x0)
        plant.fmu.setReal([plant.vr["i_v"], plant.vr["F_ext"]], list(u0.values()))
        exact = _directional(plant, derivatives + outputs, [known], [1.0])
        tolerance = 1e-5 * np.maximum(np.abs(fd), np.abs(exact)) + 1e-9 * np.max(np.abs(exact)) + 1e-300
        assert np.all(np.abs(exact - fd) <= tolerance), (known, exact, fd)
    # a seed over several knowns is the sum of their columns; a state's own row is the identity
    combined = _directional(plant, derivatives, ["s_y", "s_p_A", "i_v"], [1.0, 2.0, -3.0])
    parts = sum(w * _directional(plant, derivatives, [k], [1.0]) for k, w in (("s_y", 1.0), ("s_p_A", 2.0),
                                                                             ("i_v", -3.0)))
    np.testing.assert_allclose(combined, parts, rtol=1e-12, atol=1e-300)
    assert _directional(plant, ["s_v"], ["s_v", "s_y"], [1.0, 5.0])[0] == 1.0
    # what is not a known or an unknown of the equations is named
    assert plant.call("fmi2GetDirectionalDerivative", (ctypes.c_uint32 * 1)(plant.vr["y"]), 1,
                      (ctypes.c_uint32 * 1)(plant.vr["M"]), 1, (ctypes.c_double * 1)(1.0),
                      (ctypes.c_double * 1)()) == 3
    assert "M is not a known of the equations" in plant.last()


def test_the_co_simulation_plant_gives_the_same_directional_derivatives_at_its_state(sets, tmp_path):
    cs = _Plant(sets[2] / "Plant.fmu", tmp_path, kind=FMU2Slave)
    cs.fmu.setReal([cs.vr["i_v"]], [3e-4])
    for k in range(50):
        cs.fmu.doStep(k * 1e-3, 1e-3)
    states = [s for s, _ in PLANT.exchange.states]
    x = np.array(cs.fmu.getReal([cs.vr[s] for s in states]))
    derivatives = [d for _, d in PLANT.exchange.states]
    ours = _directional(cs, derivatives + ["p_L"], ["s_p_A", "i_v"], [1.0, 1.0])
    me = _Plant(sets[2] / "Plant.fmu", tmp_path)
    me.fmu.enterContinuousTimeMode()
    me.set_states(x)
    me.fmu.setReal([me.vr["i_v"]], [3e-4])
    assert np.array_equal(_directional(me, derivatives + ["p_L"], ["s_p_A", "i_v"], [1.0, 1.0]), ours)
    # and the locals read in co-simulation are the state and its derivatives
    me_dx = me.derivatives()
    assert np.array_equal(np.array(cs.fmu.getReal([cs.vr[d] for d in derivatives])), me_dx)


def test_event_indicators_change_sign_where_the_equations_switch(sets, tmp_path):
    plant = _Plant(sets[2] / "Plant.fmu", tmp_path)
    assert plant.md.numberOfEventIndicators == PLANT.exchange.n_event_indicators == STRUCTURE["n_switches"] + 4
    plant.fmu.enterContinuousTimeMode()
    x = _moved_state()

    def indicators(x, i_v=0.0):
        plant.set_states(x)
        plant.fmu.setReal([plant.vr["i_v"]], [i_v])
        return plant.indicators()
    base = indicators(x)
    # the spool's direction (the flow's metering edges), its saturation, the bristles' direction
    for state, value in ((4, -1.2e-4), (4, 6e-3), (1, -0.05)):
        moved = x.copy()
        moved[state] = value
        assert np.any(np.sign(indicators(moved)) != np.sign(base)), (state, value)
    # the end of the stroke and the vapour pressure: the last four
    stroke = 0.99 * PLANT.variable("V_t").start / (2 * PLANT.variable("A").start)
    end = x.copy()
    end[0] = 1.01 * stroke
    assert indicators(end)[-4] < 0 < base[-4]
    floor = PLANT.variable("p_vap").start - PLANT.variable("p_atm").start
    low = x.copy()
    low[3] = floor - 10.0
    z = indicators(low)
    assert z[-1] < 0 < base[-1]
    # beyond the domain the derivatives stay finite (the equations at the nearest state inside), and an accepted
    # step that ends there is an error naming the chamber
    assert np.all(np.isfinite(plant.derivatives()))
    enter, terminate = ctypes.c_int(), ctypes.c_int()
    assert plant.call("fmi2CompletedIntegratorStep", 1, ctypes.byref(enter), ctypes.byref(terminate)) == 3
    assert "chamber B reached the oil's vapour pressure" in plant.last()


def test_model_exchange_misuse_is_refused_by_name(sets, tmp_path):
    plant = _Plant(sets[2] / "Plant.fmu", tmp_path)
    assert plant.call("fmi2DoStep", ctypes.c_double(0.0), ctypes.c_double(1e-3), 1) == 3
    assert "instantiated for Model Exchange" in plant.last()
    x = (ctypes.c_double * 7)()
    assert plant.call("fmi2SetContinuousStates", x, 6) == 3
    assert "6 states asked, Plant has 7" in plant.last()
    x[2] = float("nan")
    assert plant.call("fmi2SetContinuousStates", x, 7) == 3 and "state s_p_A = nan" in plant.last()
    assert plant.call("fmi2CompletedIntegratorStep", 1, ctypes.byref(ctypes.c_int()), ctypes.byref(ctypes.c_int())) \
        == 3
    assert "needs continuous-time mode" in plant.last()
    s_y = (ctypes.c_uint32 * 1)(plant.vr["s_y"])
    assert plant.call("fmi2SetReal", s_y, 1, (ctypes.c_double * 1)(0.1)) == 3
    assert "s_y is a local variable" in plant.last()
    # the sampled sensors have no place in Model Exchange: refused at initialisation, naming the parameter
    with pytest.raises(Exception):
        _Plant(sets[2] / "Plant.fmu", tmp_path / "sensors", sensors="modelled")
    # and a controller, co-simulation only, is not instantiated for Model Exchange
    assert read_model_description(str(sets[2] / "BS2.fmu")).modelExchange is None
    with pytest.raises(ValueError, match="is not a Model Exchange FMU"):
        ExchangeParticipant("BS2", sets[2] / "BS2.fmu")


def test_the_states_declare_their_nominals_and_each_event_indicator_says_which_switch_it_is(built):
    from fmus.plant.layout import STATE_SCALE, STATES
    for kind in ("native", "fmi3"):
        md = read_model_description(str(built[kind] / "Plant.fmu"))
        nominal = {v.name: float(v.nominal) for v in md.modelVariables if v.name.startswith("s_")}
        assert nominal == {f"s_{name}": scale for name, scale in zip(STATES, STATE_SCALE)}, (kind, nominal)
    md = read_model_description(str(built["fmi3"] / "Plant.fmu"))
    texts = [v.description for v in md.modelVariables if v.name.startswith("event_indicator[")]
    assert len(texts) == PLANT.exchange.n_event_indicators and len(set(texts)) >= len(texts) - 4
    assert "x_v reaches its upper limit x_v_max" in " ".join(texts) and "end of the stroke at +y" in texts[-4]


def test_fmpy_s_euler_at_a_step_too_long_for_the_plant_is_told_to_take_a_smaller_step(built):
    # in a process of its own, with FMPy's own logger: a logger handed to simulate_fmu becomes the one FMPy's
    # native proxy calls for the whole process, and is freed when the call returns (every FMU that logs after it,
    # in this process, would call freed memory)
    import sys
    script = ("import sys; from fmpy import simulate_fmu\n"
              "try:\n"
              f"    simulate_fmu({str(built['native'] / 'Plant.fmu')!r}, fmi_type='ModelExchange', solver='Euler', "
              "step_size=1e-3, stop_time=0.2, start_values={'i_v': 2e-3})\n"
              "except Exception as err:\n"
              "    print('failed:', err)\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert "failed:" in out.stdout and "take a smaller step" in out.stdout, out.stdout[-2000:] + out.stderr[-2000:]
