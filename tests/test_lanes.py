"""Several loops at once: the core's batched step (the Plant 4 at a time in AVX2's lanes, hs_rodas.h; the
controllers' laws 4 at a time, hs_law.h) and the master's run_lanes give each plant, each law, each loop and each
study row what it gets alone, to the bit."""
import ctypes

import numpy as np
import pytest

from cosim.master import CoSimulation
from cosim.participant import CoSimulationError
from fmus.plant import binding
from hydroservo import core
from hydrostudies import robustness as R
from hydrostudies.scenarios import Scenario

T = 1.5  # s of each loop: past the start-up, where the integrator's proposal first reaches the 1 ms interval


def _commands(parameters: dict, seconds: float) -> np.ndarray:
    """The valve currents a BS2 sine loop gives a plant of ``parameters``."""
    return Scenario("bs2", "sine", t_end=seconds, engine="core", parameters={"Plant": parameters}).run(
        record=["i_v"])["i_v"]


def _bits(values) -> bytes:
    return np.asarray(values, dtype=float).tobytes()


def _step_all(instances, commands, steps, together: bool):
    """Each plant stepped by its commands, alone (hs_do_step) or at once (hs_do_step_lanes): (statuses, outputs)
    per step."""
    lib = core.library().dll
    vr = (ctypes.c_uint * 1)(instances[0].info.by_name["i_v"].value_reference)
    handles = (ctypes.c_void_p * len(instances))(*[x.handle for x in instances])
    status = (ctypes.c_int * len(instances))()
    trace = []
    for k in range(steps):
        t = k * 1_000_000 / 1e9
        h = (k + 1) * 1_000_000 / 1e9 - t
        for x, c in zip(instances, commands):
            lib.hs_set_real(x.handle, vr, 1, (ctypes.c_double * 1)(c[min(k, len(c) - 1)]))
        if together:
            lib.hs_do_step_lanes(handles, len(instances), t, h, status)
            statuses = list(status)
        else:
            statuses = [lib.hs_do_step(x.handle, t, h, 1) for x in instances]
        outputs = [_bits(x.output_values()) if s <= 1 else x.last_message() for x, s in zip(instances, statuses)]
        trace.append((statuses, outputs))
        if all(s > 1 for s in statuses):
            break
    return trace


def _started(parameters: list) -> list:
    out = []
    for p in parameters:
        x = core.Instance("Plant", parameters=p)
        x.start(0.0, 100.0)
        out.append(x)
    return out


def test_the_batched_step_gives_each_plant_its_own_step_to_the_bit_and_steps_them_in_lanes():
    spec = R.Spec.read(None)
    factors = R.draw(spec, 6, 7, "lhs")
    plants = [R.sample_parameters(spec, factors[i], i, "sine", T)["Plant"] for i in range(6)]
    plants[4] = dict(plants[4], friction=0)  # another variant in the middle: the groups of one variant are 4 + 1 + 1
    plants.insert(2, dict(plants[1], sensors=1, noise_seed=5))  # the noisy sensors: their bits are the lane's too
    commands = [_commands({k: v for k, v in p.items() if k not in ("sensors", "noise_seed")}, T) for p in plants]
    steps = round(T / 1e-3)
    before = binding.lanes_done()
    alone = _step_all(_started(plants), commands, steps, together=False)
    between = binding.lanes_done()
    together = _step_all(_started(plants), commands, steps, together=True)
    assert together == alone
    assert between == before  # stepping one by one takes no lanes
    # most of the plants' steps after the start-up were taken in lanes (the rest by the scalar integrator)
    assert binding.lanes_done() - between > 0.5 * 4 * (steps - 300)


def test_a_plant_that_fails_ends_alone_with_its_own_message_and_the_others_go_on():
    plants = [{}, {"k": 100.0}, {"M": 12.0}, {"beta": 8e8}]  # the second runs to the end of its stroke
    commands = [np.full(400, 0.05)] * 4
    alone = _step_all(_started(plants), commands, 400, together=False)
    together = _step_all(_started(plants), commands, 400, together=True)
    assert together == alone
    failed = [k for k, (statuses, _) in enumerate(together) if statuses[1] > 1]
    assert failed and "end of the stroke" in together[failed[0]][1][1]
    assert all(s <= 1 for s in together[-1][0][::2]) and len(together) == 400


def test_the_batched_step_refuses_what_a_step_refuses_naming_the_instance():
    good = _started([{}, {}])
    waiting = core.Instance("Plant", name="waiting")
    waiting.instantiate()  # not initialised: a step is refused
    handles = (ctypes.c_void_p * 3)(good[0].handle, waiting.handle, good[1].handle)
    status = (ctypes.c_int * 3)()
    worst = core.library().dll.hs_do_step_lanes(handles, 3, 0.0, 1e-3, status)
    assert worst == 3 and list(status) == [0, 3, 0]
    alone = core.Instance("Plant", name="alone")
    alone.instantiate()
    assert core.library().dll.hs_do_step(alone.handle, 0.0, 1e-3, 1) == 3
    assert waiting.last_message() == alone.last_message() and "initialised" in alone.last_message()
    assert good[0].get("y") == good[1].get("y")


@pytest.mark.parametrize("controller", ["pi", "bs1", "bs2", "bs2of"])
def test_run_lanes_gives_every_loop_what_run_gives_it_failures_included(controller):
    spec = R.Spec.read(None)
    factors = R.draw(spec, 5, 11, "lhs")
    scenarios = []
    for i in range(5):
        p = R.sample_parameters(spec, factors[i], i, "step", T)
        if i == 3:  # a supply too low for the gains: BS2's adaptation diverges (an error of its own)
            p["Plant"] = dict(p["Plant"], p_s=2.5e6)
        if i == 1:  # a stroke of +-29 mm: the 50 mm step drives the piston to its end
            p["Plant"] = dict(p["Plant"], V_t=0.07 * core.library().model("Plant").by_name["V_t"].start)
        scenarios.append(Scenario(controller, "step", t_end=T, engine="core", parameters={k: v for k, v in p.items()
                                                                                         if v}))
    record = list(R.RECORDED)

    def outcome(result):
        recording = result.recording if isinstance(result, CoSimulationError) else result
        meta = {k: v for k, v in recording.metadata.items() if k != "wall_time"}
        return (str(result) if isinstance(result, CoSimulationError) else "ok", _bits(recording.time),
                [_bits(recording[n]) for n in record], meta)
    alone = []
    before = core.law_lanes_done()
    for s in scenarios:
        try:
            alone.append(outcome(s.run(record=record)))
        except CoSimulationError as err:
            alone.append(outcome(err))
    between = core.law_lanes_done()
    lanes = []
    for s in scenarios:
        participants = s.participants()
        for p in participants:
            p.start(0.0, T)
        lanes.append(participants)
    together = [outcome(r) for r in CoSimulation(lanes[0], 1e-3).run_lanes(lanes, T, record=record)]
    assert together == alone
    assert alone[0][0] == "ok" and "end of the stroke" in alone[1][0]
    # BS2's and BS2OF's samples evaluate their laws 4 at a time in lanes (PI has no generated law, BS1's is too
    # small to pay for the lanes: fmus/controller/bs1/bs1.c); a loop alone takes none.  Every sample of the 5
    # loops but the fifth's is in lanes until the first loop fails, and at least 2 of every 3 after it
    steps = round(T / 1e-3)
    assert between == before
    if controller in ("bs2", "bs2of"):
        assert core.law_lanes_done() - between >= 2 * steps
    else:
        assert core.law_lanes_done() == between


def test_run_lanes_refuses_lanes_of_another_loop():
    a = Scenario("pi", "step", t_end=0.1, engine="core").participants()
    b = Scenario("bs1", "step", t_end=0.1, engine="core").participants()
    with pytest.raises(ValueError, match="not this co-simulation's"):
        CoSimulation(a, 1e-3).run_lanes([a, b], 0.1)


@pytest.mark.parametrize("name", ["bs1_law", "bs2_law", "bs2_law_branch", "bs2of_law", "bs2of_law_branch"])
def test_every_law_in_lanes_gives_each_lane_the_scalar_law_s_bits(name):
    law = core.Law(name)
    rng = np.random.default_rng(3)
    n_in, n_c = len(law.inputs), law.n_constants
    # ordinary points, magnitudes from 1e-8 to 1e8, and the values where IEEE arithmetic has its corner cases
    special = np.array([0.0, -0.0, 1e-310, -1e-310, 1e300, -1e300, np.inf, -np.inf, np.nan, 1.0])
    cases = [(rng.normal(size=(4, n_in)), rng.normal(size=(4, n_c))),
             (rng.normal(size=(4, n_in)) * 10.0 ** rng.integers(-8, 9, (4, n_in)),
              rng.normal(size=(4, n_c)) * 10.0 ** rng.integers(-8, 9, (4, n_c)))]
    cases += [(rng.choice(special, (4, n_in)), rng.normal(size=(4, n_c))) for _ in range(3)]
    for inputs, constants in cases:
        got = law.evaluate_lanes(inputs, constants)
        want = np.array([law.evaluate(inputs[k], constants[k]) for k in range(4)])
        # a NaN's sign and payload are the compiler's choice of operand order (a sample makes every NaN the
        # one quiet NaN, hs_sample_law): NaN where the scalar law gives NaN, every other value its bits
        assert np.array_equal(np.isnan(got), np.isnan(want))
        assert np.where(np.isnan(got), 0.0, got).tobytes() == np.where(np.isnan(want), 0.0, want).tobytes()
