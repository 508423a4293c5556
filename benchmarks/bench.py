"""Benchmarks: figures to compare against the project's speed targets (not tests).

    python benchmarks/bench.py

* PI closed loop, sine reference, 20 s at 1 kHz: wall time (with and without
  loading the FMUs), real-time factor;
* plant cost per communication step: the layer-1 integrator alone, and the
  Plant FMU's setReal + doStep + getReal, both replaying the currents of
  that run;
* the FMI floor: the same loop with FMUs of the same interface and FMI glue
  but no computation, and the ratio of the real loop to it;
* BS1 and BS2: cost of one control-law evaluation (the generated law in
  CPython and compiled ahead of time, and a whole sample with branch, guard
  and adaptation), and the closed loop's wall time and real-time factor for
  the same 20 s sine;
* the BS2 sine loop in our master and in libcosim, as a ratio.

Wall times are the best of REPEAT runs.

Targets: PI loop at most 1.5 s wall (real-time factor >= 13), plant at most
50 us per 1 ms step, BS2 law at most 100 us in CPython, BS2 loop real-time
factor >= 10.
"""
from __future__ import annotations

import ctypes
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import build_fmus  # noqa: E402
from cosim.master import CoSimulation, Slave  # noqa: E402

T_END, H = 20.0, 1e-3
#: wall times are the best of this many runs (as timeit reports), against a busy machine's noise
REPEAT = 3


def law_cost(controller: str, repeat: int = 20000) -> tuple[float, float, float]:
    """Seconds per evaluation of the generated law in CPython, compiled ahead of time, and per whole sample."""
    import importlib.util
    from hydroservo import backstepping as B
    from hydroservo import laws_aot
    from hydroservo import parameters as P
    with tempfile.TemporaryDirectory() as tmp:
        laws_aot.compile_ahead_of_time(tmp)
        path = next(Path(tmp).glob("_laws_aot.*"))
        spec = importlib.util.spec_from_file_location("_laws_aot", path)
        compiled = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(compiled)
    if controller == "bs1":
        c = B.BS1Controller(P.controller_model_parameters())
        refs = (0.01, 0.1, -1.0, -10.0)
        args = (0.012, 0.09, 50.0, *c.theta_hat, c.lambda_hat, *refs, *c.constants)
        python, native = B._bs1.bs1_law, compiled.bs1_law
        c._law = native
        sample = lambda: c.sample(0.012, 0.09, 2e6, refs)
    else:
        c = B.BS2Controller(P.controller_model_parameters())
        refs = (0.01, 0.1, -1.0, -10.0, 100.0, 1000.0)
        args = (0.012, 0.09, 50.0, 30.0, 300.0, *c.theta_hat, c.b_hat, c.lambda_hat, *refs, 2500.0, 1.0,
                *c.constants)
        python, native = B._bs2.bs2_law, compiled.bs2_law
        c._law, c._branch = native, compiled.bs2_law_branch
        sample = lambda: c.sample(0.012, 0.09, 2e6, 1e-4, 1e-3, refs)
    times = []
    for fn in (python, native):
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn(*args)
        times.append((time.perf_counter() - t0) / repeat)
    theta0, lambda0, b0 = list(c.theta_hat), c.lambda_hat, getattr(c, "b_hat", None)
    t0 = time.perf_counter()
    for _ in range(repeat):
        # the same sample over and over would wind the estimates up: restore them each time
        c.theta_hat[:] = theta0
        c.lambda_hat = lambda0
        if b0 is not None:
            c.b_hat = b0
        sample()
    return times[0], times[1], (time.perf_counter() - t0) / repeat


def pi_loop(fmu_dir: Path, names=("Reference", "PI", "Plant"), stems=None):
    """(recording, best wall time, best loop time) of REPEAT runs of the 20 s sine loop."""
    runs = [_timed_loop(fmu_dir, names, stems) for _ in range(REPEAT)]
    return runs[0][0], min(r[1] for r in runs), min(r[2] for r in runs)


def _timed_loop(fmu_dir: Path, names, stems):
    stems = stems or names
    slaves = [Slave(n, fmu_dir / f"{s}.fmu") for n, s in zip(names, stems)]
    sim = CoSimulation(slaves, H)
    loop_time = {}
    original = sim._loop

    def timed(*args):
        t0 = time.perf_counter()
        original(*args)
        loop_time["loop"] = time.perf_counter() - t0
    sim._loop = timed
    t0 = time.perf_counter()
    rec = sim.run(T_END)
    return rec, time.perf_counter() - t0, loop_time["loop"]


def plant_fmu_cost(fmu_dir: Path, currents: np.ndarray) -> float:
    """Mean seconds per setReal + doStep + getReal of Plant.fmu, replaying ``currents``."""
    s = Slave("Plant", fmu_dir / "Plant.fmu")
    s.instantiate(0.0, T_END)
    s.exit_initialization(0.0)
    vr = (ctypes.c_uint32 * 1)(s.variables["i_v"].valueReference)
    value = (ctypes.c_double * 1)()
    out = np.zeros(len(s.outputs))
    ptr = out.ctypes.data
    t0 = time.perf_counter()
    for k, i_v in enumerate(currents):
        value[0] = i_v
        s._set_real(s._c, vr, 1, value)
        s._do_step(s._c, k * H, H, 1)
        s._get_real(s._c, s.out_vr, len(s.outputs), ptr)
    elapsed = time.perf_counter() - t0
    s.free()
    return elapsed / len(currents)


def plant_layer1_cost(currents: np.ndarray) -> tuple[float, float]:
    """Mean seconds per step of the layer-1 plant, and mean integrator steps per communication step."""
    from hydroservo import parameters as P
    from hydroservo import plant
    values = P.default_plant_parameters()
    values.update({p.name: p.default for p in P.PLANT_INITIAL})
    p = plant.Plant(values, **P.REALISTIC)
    p.step(H, 0.0)
    p = plant.Plant(values, **P.REALISTIC)
    t0 = time.perf_counter()
    for i_v in currents:
        p.step(H, i_v)
    return (time.perf_counter() - t0) / len(currents), p.steps / len(currents)


def build_null_fmus(out: Path) -> None:
    from pythonfmu.builder import FmuBuilder
    sys.path.insert(0, str(build_fmus.FMU_SOURCES))
    for sub, name in (("plant", "Plant"), ("reference", "Reference"), ("controller", "PI")):
        sys.path.insert(0, str(build_fmus.FMU_SOURCES / sub))
    with tempfile.TemporaryDirectory() as tmp:
        shim = build_fmus.compile_shim(Path(tmp))
        for name, real in (("NullReference", "reference/Reference.py"), ("NullPI", "controller/PI.py"),
                           ("NullPlant", "plant/Plant.py")):
            fmu = out / f"{name}.fmu"
            FmuBuilder.build_FMU(ROOT / "benchmarks" / "null_fmus" / f"{name}.py", dest=fmu,
                                 project_files=[build_fmus.PACKAGE, build_fmus.FMU_SOURCES / "fmu_base.py",
                                                build_fmus.FMU_SOURCES / real])
            build_fmus.patch(fmu, name, shim, {})


def main() -> None:
    fmu_dir = ROOT / "build" / "fmus"
    build_fmus.build(fmu_dir)
    _timed_loop(fmu_dir, ("Reference", "PI", "Plant"), None)  # warm the extraction cache
    rec, wall, loop = pi_loop(fmu_dir)
    print(f"PI loop, sine, {T_END:g} s at {1 / H:g} Hz: wall {wall:.3f} s (loop alone {loop:.3f} s), "
          f"real-time factor {T_END / wall:.1f} (target: wall <= 1.5 s, factor >= 13)")
    currents = rec["i_v"][:-1].copy()
    layer1, steps = plant_layer1_cost(currents)
    print(f"plant, layer 1 (integrator): {1e6 * layer1:.1f} us per 1 ms step, {steps:.2f} integrator steps each")
    fmu_cost = plant_fmu_cost(fmu_dir, currents)
    print(f"plant, Plant.fmu setReal + doStep + getReal: {1e6 * fmu_cost:.1f} us per 1 ms step (target <= 50 us)")
    with tempfile.TemporaryDirectory() as tmp:
        null_dir = Path(tmp)
        build_null_fmus(null_dir)
        _, null_wall, null_loop = pi_loop(null_dir, stems=("NullReference", "NullPI", "NullPlant"))
    print(f"FMI floor (same interfaces and glue, no computation): loop {null_loop:.3f} s, "
          f"{1e6 * null_loop / (T_END / H):.1f} us per step; loop / floor = {loop / null_loop:.2f}")
    for controller, name in (("bs1", "BS1"), ("bs2", "BS2")):
        python, native, whole = law_cost(controller)
        print(f"{name} law: {1e6 * python:.1f} us per evaluation in CPython, {1e6 * native:.2f} us compiled ahead "
              f"of time (as in {name}.fmu), {1e6 * whole:.1f} us per whole sample as the FMU runs it (compiled law, "
              "branch, guard, adaptation)"
              + (" (target <= 100 us in CPython)" if controller == "bs2" else ""))
        _, wall, loop = pi_loop(fmu_dir, names=("Reference", name, "Plant"))
        print(f"{name} loop, sine, {T_END:g} s at {1 / H:g} Hz: wall {wall:.3f} s (loop alone {loop:.3f} s), "
              f"real-time factor {T_END / wall:.1f}" + (" (target >= 10)" if controller == "bs2" else ""))
    master, peer = beside_libcosim(fmu_dir)
    print(f"BS2 loop, sine, {T_END:g} s, Jacobi, beside libcosim (loading included in both): our master "
          f"{master:.3f} s, libcosim {peer:.3f} s; libcosim / ours = {peer / master:.2f}")


def beside_libcosim(fmu_dir: Path) -> tuple[float, float]:
    """Wall seconds of the BS2 sine loop in our master and in libcosim (the same SSP, both Jacobi)."""
    from cosim.peers import run_libcosim
    from cosim.scenarios import Scenario
    scenario = Scenario("bs2", "sine", t_end=T_END, step_size=H, scheme="jacobi", fmu_dir=fmu_dir)
    with tempfile.TemporaryDirectory() as tmp:
        ssp = scenario.write_ssp(Path(tmp) / "bs2.ssp")
        signals = ["Plant.y", "Plant.p_L", "BS2.i_v"]
        run_libcosim(ssp, 1.0, H, signals)  # warm both: imports, the FMUs' extraction
        scenario.run()
        master, peer = [], []
        # alternate, so that a slow phase of a shared machine hits both
        for _ in range(REPEAT):
            t0 = time.perf_counter()
            scenario.run()
            master.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_libcosim(ssp, T_END, H, signals)
            peer.append(time.perf_counter() - t0)
    return min(master), min(peer)


if __name__ == "__main__":
    main()
