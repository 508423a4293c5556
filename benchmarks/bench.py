"""Benchmarks: figures to compare against the project's speed targets (not tests).

    python benchmarks/bench.py

* PI closed loop, sine reference, 20 s at 1 kHz: wall time (with and without
  loading the FMUs), real-time factor;
* plant cost per communication step: the layer-1 integrator alone, and the
  Plant FMU's setReal + doStep + getReal, both replaying the currents of
  that run;
* the FMI floor: the same loop with FMUs of the same interface and FMI glue
  but no computation, and the ratio of the real loop to it;
* BS1: cost of one control-law evaluation (the generated law alone, and a
  whole sample with branch, guard and adaptation), and the BS1 closed loop's
  wall time and real-time factor for the same 20 s sine.

Targets (issue 2): PI loop at most 1.5 s wall (real-time factor >= 13),
plant at most 50 us per 1 ms step.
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


def law_cost(controller: str, repeat: int = 20000) -> tuple[float, float]:
    """Seconds per evaluation of the generated law, and per whole sample, of ``controller``."""
    from hydroservo import backstepping as B
    from hydroservo import parameters as P
    c = B.BS1Controller(P.controller_model_parameters())
    refs = (0.01, 0.1, -1.0, -10.0)
    args = (0.012, 0.09, 50.0, *c.theta_hat, c.lambda_hat, *refs, *c.gains, *c.adapt, c.gamma)
    law = B.bs1_law
    t0 = time.perf_counter()
    for _ in range(repeat):
        law(*args)
    alone = (time.perf_counter() - t0) / repeat
    t0 = time.perf_counter()
    for k in range(repeat):
        c.sample(0.012, 0.09, 2e6, refs)
    return alone, (time.perf_counter() - t0) / repeat


def pi_loop(fmu_dir: Path, names=("Reference", "PI", "Plant"), stems=None):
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
    pi_loop(fmu_dir)  # warm the extraction cache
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
    alone, whole = law_cost("bs1")
    print(f"BS1 law: {1e6 * alone:.1f} us per evaluation of the generated law, {1e6 * whole:.1f} us per sample "
          "(law, branch, guard, adaptation)")
    pi_loop(fmu_dir, names=("Reference", "BS1", "Plant"))
    _, wall, loop = pi_loop(fmu_dir, names=("Reference", "BS1", "Plant"))
    print(f"BS1 loop, sine, {T_END:g} s at {1 / H:g} Hz: wall {wall:.3f} s (loop alone {loop:.3f} s), "
          f"real-time factor {T_END / wall:.1f}")


if __name__ == "__main__":
    main()
