"""Benchmarks: speed figures beside their targets and beside the peer (not tests).

    python benchmarks/bench.py

One run prints, on this machine:

* the closed loops (sine reference, 20 s at 1 kHz, Gauss-Seidel) in our master with the
  native FMUs, with the native FMI 3.0 FMUs, with the pythonfmu FMUs, and on the in-process core:
  wall time (loading included) and real-time factor, best of REPEAT;
* the native Plant FMU's cost per 1 ms step through our master, its FMI calls included:
  the PI loop minus the same loop with a Plant that computes nothing, plus that null
  Plant's own calls (per step of the loop alone: a long run less a short one, so that
  instantiation cancels and loading is outside);
* the FMI floor: a loop of FMUs with the same interfaces and glue that compute nothing
  (native FMI 2, native FMI 3 and pythonfmu), per step and per FMI call of the master, measured the
  same way;
* benchmarks/breakdown.py counts the instructions of each part of a step with callgrind;
* fmusim running the native Plant for 20 s (a sine current from an input file): co-simulation in
  FMI 2 and FMI 3, and Model Exchange with CVODE (FMI 2 and FMI 3, rtol 1e-8);
* the BS2 loop with the Plant as Model Exchange in our master (cosim.exchange, 2 s), and with BS2 as
  a Scheduled Execution FMU (cosim.scheduled);
* the BS2 loop in our master beside libcosim (Jacobi, the native SSP package), as a ratio.

Targets: native BS2 loop <= 0.25 s (real-time factor >= 80); native Plant <= 3 us per 1 ms step.
Baseline of 2026-12-14 (the pythonfmu set before the compiled core): BS2 loop 1.41 s, PI loop
0.62 s, pythonfmu FMI floor 20 us per step, Plant FMU 7.4 us per step.
"""
from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import build_fmus  # noqa: E402
from fmus import build as fmu_build  # noqa: E402
from cosim.master import CoSimulation  # noqa: E402
from cosim.participant import FmuParticipant  # noqa: E402
from fmus.controller import CONTROLLERS  # noqa: E402
from fmus.plant import PLANT  # noqa: E402
from fmus.reference import REFERENCE  # noqa: E402
from hydrostudies.scenarios import Scenario  # noqa: E402

T_END, H = 20.0, 1e-3
STEPS = int(round(T_END / H))
#: wall times are the best of this many runs (as timeit reports), against a busy machine's noise
REPEAT = 5

NULL_MODEL = '''/* {name}: the interface of {model} and the FMI glue, computing nothing (the benchmark's FMI floor). */
#include "hs_component.h"
#include "{stem}.h"
static int initialize(hs_instance *c) {{ (void)c; return HS_OK; }}
static int step(hs_instance *c, double t, double h) {{ (void)c; (void)t; (void)h; return HS_OK; }}
const hs_model hs_model_{lower} = {{"{name}", HS_{upper}_N_VARIABLES, hs_{lower}_variables, HS_{upper}_N_REAL,
    HS_{upper}_N_INTEGER, HS_{upper}_N_STRING, 0, initialize, step, NULL}};
'''


def null_specs(folder: Path) -> dict:
    """Null models with the interfaces of the Reference, the PI and the Plant.

    Returns
    -------
    dict
        Real model name -> null ModelSpec.
    """
    out = {}
    for spec in (REFERENCE, CONTROLLERS["pi"].spec, PLANT):
        name = f"Null{spec.name}"
        null = replace(spec, name=name, description=f"{spec.name} computing nothing", sources=())
        source = folder / f"{name.lower()}.c"
        source.write_text(NULL_MODEL.format(name=name, model=spec.name, stem=null.stem, lower=name.lower(),
                                            upper=name.upper()))
        out[spec.name] = replace(null, sources=(str(source),))
    return out


def loop_wall(participants) -> float:
    """Best wall time of REPEAT 20 s runs (participants made anew each time, loading included).

    Returns
    -------
    float
    """
    best = math.inf
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        CoSimulation(participants(), H).run(T_END, record=())
        best = min(best, time.perf_counter() - t0)
    return best


def loop_only(make, steps: int = STEPS) -> float:
    """Best wall seconds of a run of ``steps`` communication steps, its participants loaded before the clock.

    Returns
    -------
    float
    """
    best = math.inf
    for _ in range(REPEAT):
        simulation = CoSimulation(make(), H)
        t0 = time.perf_counter()
        simulation.run(steps * H, record=())
        best = min(best, time.perf_counter() - t0)
    return best


def per_step(make, steps: int = STEPS) -> float:
    """Wall seconds per step of the loop alone: a long run less a short one, over the steps between.

    Instantiation, initialisation and the master's set-up are in both runs and cancel; loading the FMUs
    is outside both.  (Until 2026-12-18 the floor was a whole run's wall over its steps, loading
    included: 2.76 us per step, more than the in-process core's whole step.)

    Returns
    -------
    float
    """
    short = max(steps // 20, 10)
    return (loop_only(make, steps) - loop_only(make, short)) / (steps - short)


def fmu_loop(folder: Path, names, stems=None):
    stems = stems or names
    return lambda: [FmuParticipant(n, folder / f"{s}.fmu") for n, s in zip(names, stems)]


def main() -> None:
    folders = build_fmus.build(ROOT / "build", quiet=True)
    native, python = folders["native"], folders["python"]
    print(f"closed loops, sine, {T_END:g} s at {1 / H:g} Hz, Gauss-Seidel: wall time (best of {REPEAT}, loading "
          "included) and real-time factor")
    fmi3 = folders["fmi3"]
    print(f"{'loop':8} {'native FMUs':>22} {'native FMI 3 FMUs':>22} {'pythonfmu FMUs':>22} {'in-process core':>22}")
    walls = {}
    for controller in CONTROLLERS.values():
        names = ("Reference", controller.fmu, "Plant")
        core = lambda c=controller: Scenario(c.name, "sine", engine="core").participants()
        row = {kind: loop_wall(make) for kind, make in (("native", fmu_loop(native, names)),
                                                        ("fmi3", fmu_loop(fmi3, names)),
                                                        ("python", fmu_loop(python, names)), ("core", core))}
        walls[controller.name] = row
        print(f"{controller.label:8} " + " ".join(f"{row[k]:8.3f} s (RTF {T_END / row[k]:5.0f})"
                                                  for k in ("native", "fmi3", "python", "core")))
    from cosim.scheduled import ScheduledParticipant
    clocked = folders["clocked"]
    scheduled = loop_wall(lambda: [FmuParticipant("Reference", fmi3 / "Reference.fmu"),
                                   ScheduledParticipant("BS2", clocked / "BS2.fmu"),
                                   FmuParticipant("Plant", fmi3 / "Plant.fmu")])
    print(f"BS2 with its FMI 3 Scheduled Execution FMU (the clock ticked by the master), the rest FMI 3: "
          f"{scheduled:.3f} s (RTF {T_END / scheduled:.0f})")
    print(f"  targets: native BS2 loop <= 0.25 s (RTF >= 80): {walls['bs2']['native']:.3f} s; "
          f"baseline 2026-12-14 (pythonfmu, before the core): BS2 1.41 s, PI 0.62 s")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        nulls = null_specs(tmp)
        null_native, null_fmi3, null_python = tmp / "native", tmp / "fmi3", tmp / "python"
        for folder in (null_native, null_fmi3, null_python):
            folder.mkdir()
        for spec in nulls.values():
            fmu_build.build_native(spec, null_native, tmp / "work")
            fmu_build.build_fmi3(spec, null_fmi3, tmp / "work")
            fmu_build.build_python(spec, null_python, tmp / "work")
        names = ("Reference", "PI", "Plant")
        stems = [nulls[n].name for n in names]
        floor = {"native": per_step(fmu_loop(null_native, names, stems)),
                 "fmi3": per_step(fmu_loop(null_fmi3, names, stems)),
                 "python": per_step(fmu_loop(null_python, names, stems))}
        print("FMI floor (the same interfaces and glue, no computation; 3 FMUs, 9 FMI calls per step; the loop alone, "
              "loading excluded):")
        for kind, step in floor.items():
            calls = "fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64" if kind == "fmi3" else \
                "fmi2SetReal, fmi2DoStep, fmi2GetReal"
            print(f"  {kind:7} FMUs: {1e6 * step:6.3f} us per step, {1e6 * step / 9:6.3f} us per FMI "
                  f"call of the master ({calls})"
                  + ("; baseline 2026-12-14: 20 us per step" if kind == "python" else ""))
        # the Plant through our master: the PI loop minus the same loop with a null Plant, plus its calls
        for folder in (null_native,):
            for stem in ("Reference", "PI"):
                (folder / f"{stem}.fmu").write_bytes((native / f"{stem}.fmu").read_bytes())
        with_null_plant = per_step(lambda: [FmuParticipant("Reference", native / "Reference.fmu"),
                                            FmuParticipant("PI", native / "PI.fmu"),
                                            FmuParticipant("Plant", null_native / "NullPlant.fmu")])
        pi_loop = per_step(fmu_loop(native, ("Reference", "PI", "Plant")))
        plant = pi_loop - with_null_plant + floor["native"] / 3
        print(f"native Plant FMU through our master: {1e6 * plant:.2f} us per 1 ms step, its 3 FMI calls included, "
              f"loading excluded (target <= 3 us; baseline 2026-12-14, pythonfmu: 7.4 us)")

    fmusim = Path.home() / ".cache" / "fmusim" / "fmusim"
    if fmusim.exists():
        with tempfile.TemporaryDirectory() as tmp:
            t = np.arange(0.0, T_END + H / 2, 0.01)
            inputs = Path(tmp) / "in.csv"
            np.savetxt(inputs, np.column_stack([t, 1e-3 * np.sin(2 * np.pi * 0.5 * t)]), delimiter=",",
                       header="time,i_v", comments="")
            print(f"fmusim, native Plant, {T_END:g} s at 1 kHz with an input file and a CSV of every output "
                  f"(best of {REPEAT}):")
            for label, folder, interface in (("FMI 2 co-simulation", native, ("cs",)),
                                             ("FMI 3 co-simulation", fmi3, ("cs",)),
                                             ("FMI 2 Model Exchange, CVODE rtol 1e-8", native,
                                              ("me", "--solver", "cvode", "--tolerance", "1e-8")),
                                             ("FMI 3 Model Exchange, CVODE rtol 1e-8", fmi3,
                                              ("me", "--solver", "cvode", "--tolerance", "1e-8"))):
                command = [str(fmusim), "--interface-type", *interface, "--output-interval", repr(H), "--stop-time",
                           repr(T_END), "--input-file", str(inputs), "--output-file", str(Path(tmp) / "out.csv"),
                           str(folder / "Plant.fmu")]
                best = math.inf
                for _ in range(REPEAT):
                    t0 = time.perf_counter()
                    subprocess.run(command, check=True, capture_output=True)
                    best = min(best, time.perf_counter() - t0)
                print(f"  {label:40} {best:.3f} s wall (real-time factor {T_END / best:.0f})")
    else:
        print("fmusim: not built (tools/system-packages.sh builds it)")

    from cosim.exchange import ExchangeParticipant
    from hydrostudies.scenarios import REFERENCES
    t_me = 2.0
    for label, plant in (("co-simulation", lambda: FmuParticipant("Plant", native / "Plant.fmu")),
                         ("Model Exchange, scipy BDF rtol 1e-8", lambda: ExchangeParticipant("Plant", native / "Plant.fmu"))):
        parts = [FmuParticipant("Reference", native / "Reference.fmu", dict(REFERENCES["sine"])),
                 FmuParticipant("BS2", native / "BS2.fmu"), plant()]
        t0 = time.perf_counter()
        CoSimulation(parts, H).run(t_me, record=())
        wall = time.perf_counter() - t0
        print(f"BS2 loop, sine, {t_me:g} s, our master, the native Plant as {label}: {wall:.3f} s wall "
              f"({wall / t_me:.3f} s per simulated second)")

    master, peer = beside_libcosim(folders["native"])
    print(f"BS2 loop, sine, {T_END:g} s, Jacobi, native FMUs, beside libcosim (loading included in both): our "
          f"master {master:.3f} s, libcosim {peer:.3f} s; libcosim / ours = {peer / master:.1f}")


def beside_libcosim(fmu_dir: Path) -> tuple[float, float]:
    """Wall seconds of the BS2 sine loop in our master and in libcosim (the same SSP, both Jacobi).

    Returns
    -------
    tuple of float
    """
    from cosim.peers import run_libcosim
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
            scenario.run(record=signals)
            master.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_libcosim(ssp, T_END, H, signals)
            peer.append(time.perf_counter() - t0)
    return min(master), min(peer)


if __name__ == "__main__":
    main()
