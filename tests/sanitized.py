"""The FMUs built with AddressSanitizer and UndefinedBehaviorSanitizer, through the FMI catalogue and the
forged-state fuzz: every finding is fatal, and the run must end with none.

    python tests/sanitized.py [--out build/sanitized]

tools/sanitizers.sh runs it in CI, after the suite.  Both FMU sets are built for linux64 with the sanitizers
(the core, the native glue, the pythonfmu glue's core library and its status shim); their FMI catalogue runs
in a Python process with the sanitizers' runtime loaded first, and the fuzz in its C host, itself sanitized.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path[:0] = [str(ROOT), str(HERE)]

import catalogue  # noqa: E402
import native_hosts  # noqa: E402
from fmpy import read_model_description  # noqa: E402

import fmus  # noqa: E402
from fmus import build as fmu_build  # noqa: E402

RUNTIME = {"ASAN_OPTIONS": "detect_leaks=0:abort_on_error=1:verify_asan_link_order=0",
           "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}


def runtime() -> str:
    """The sanitizers' runtime libraries, to load before Python's own."""
    names = [subprocess.run(["cc", f"-print-file-name={lib}"], capture_output=True, text=True).stdout.strip()
             for lib in ("libasan.so", "libubsan.so")]
    return " ".join(names)


def judged(result, label: str, summary: str, started: float) -> int:
    """Print a run's line with its sanitizer findings; 1 if it went wrong (a non-zero exit or any finding)."""
    findings = [line for line in result.stderr.splitlines() if "ERROR: AddressSanitizer" in line
                or "runtime error:" in line]
    print(f"[{time.perf_counter() - started:.0f} s] {label}: {summary or '?'}; {len(findings)} sanitizer findings")
    if result.returncode != 0 or findings:
        print(result.stdout[-3000:], result.stderr[-3000:])
        return 1
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "sanitized")
    args = parser.parse_args(argv)
    if "libasan" not in os.environ.get("LD_PRELOAD", ""):
        # pythonfmu's builder instantiates the FMU's class, which loads the sanitized core: the runtime goes first
        env = dict(os.environ, **RUNTIME, LD_PRELOAD=runtime())
        return subprocess.run([sys.executable, __file__, *(argv if argv is not None else sys.argv[1:])],
                              env=env).returncode
    started = time.perf_counter()
    folders = fmu_build.build(args.out, log=print, variant=fmu_build.SANITIZED)
    print(f"[{time.perf_counter() - started:.0f} s] built")
    env = dict(os.environ, **RUNTIME, LD_PRELOAD=runtime())
    wrong = 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # the FMI catalogue of both sets, in a Python process with the runtime loaded first
        for kind in ("native", "python"):
            cases = [case for spec in fmus.specs()
                     for case in catalogue.fmu_cases(folders[kind] / f"{spec.name}.fmu", kind)]
            script = ("import pickle, sys; sys.path[:0] = [%r, %r]; import catalogue; "
                      "cases = pickle.load(open(sys.argv[1], 'rb')); "
                      "reports = catalogue.run_all(cases, 60.0); "
                      "bad = [(c.name, v) for c, r in zip(cases, reports) if (v := catalogue.verdict(c, r))]; "
                      "print(f'{len(cases)} cases, {len(bad)} went wrong'); [print(n, v) for n, v in bad[:40]]; "
                      "sys.exit(1 if bad else 0)") % (str(ROOT), str(HERE))
            import pickle
            (tmp / "cases.pkl").write_bytes(pickle.dumps(cases))
            result = subprocess.run([sys.executable, "-c", script, str(tmp / "cases.pkl")], env=env,
                                    capture_output=True, text=True, timeout=1800)
            wrong += judged(result, f"catalogue, {kind} set",
                            result.stdout.strip().splitlines()[0] if result.stdout.strip() else "", started)
        # the FMI 3 set in co-simulation, the Plant in Model Exchange (FMI 2 and 3) with its directional
        # derivatives and event indicators, the controllers in Scheduled Execution
        script = ("import sys; sys.path[:0] = [%r, %r]; import sanitized; sanitized.exercise(sys.argv[1], sys.argv[2])"
                  % (str(ROOT), str(HERE)))
        result = subprocess.run([sys.executable, "-c", script, str(folders["fmi3"]), str(folders["native"])], env=env,
                                capture_output=True, text=True, timeout=1800)
        wrong += judged(result, "FMI 3 set and Model Exchange",
                        result.stdout.strip().splitlines()[-1] if result.stdout.strip() else "", started)
        # the forged-state fuzz, the host sanitized too
        fuzz = native_hosts.state_fuzz(tmp, flags=fmu_build.SANITIZED.flags)
        for kind, flips, words in (("native", 5000, 1), ("python", 400, 0)):
            for spec in fmus.specs():
                fmu = folders[kind] / f"{spec.name}.fmu"
                folder = tmp / kind / spec.name
                with zipfile.ZipFile(fmu) as zf:
                    zf.extractall(folder)
                extra = native_hosts.python_host_environment() if kind == "python" else {}
                if extra:
                    extra["LD_PRELOAD"] = runtime() + " " + extra["LD_PRELOAD"]
                result = subprocess.run([str(fuzz), str(folder / "binaries" / "linux64" / f"{spec.name}.so"),
                                         spec.name, read_model_description(str(fmu)).guid, str(flips), str(words)],
                                        env=dict(os.environ, **RUNTIME, **extra), capture_output=True, text=True,
                                        timeout=1800)
                wrong += judged(result, f"state fuzz, {kind} set",
                                result.stdout.strip() or spec.name + ": no summary", started)
    print("sanitizers: " + ("no findings" if not wrong else f"{wrong} runs went wrong"))
    return 1 if wrong else 0


def exercise(fmi3_dir: str, native_dir: str) -> None:
    """Every FMI 3 FMU for 1 s in FMPy's co-simulation, the Plant in Model Exchange with CVode (FMI 2 and 3) under
    the example input, and its directional derivatives along each state and input (run under the sanitizers)."""
    import ctypes

    import numpy as np
    from fmpy import simulate_fmu
    runs = 0
    for spec in fmus.specs():
        simulate_fmu(str(Path(fmi3_dir) / f"{spec.name}.fmu"), stop_time=1.0, output_interval=1e-3)
        runs += 1
    table = np.genfromtxt(ROOT / "examples" / "plant_input.csv", delimiter=",", names=True)
    inputs = np.array([tuple(r) for r in table], dtype=[("time", float), ("i_v", float), ("F_ext", float)])
    for folder in (native_dir, fmi3_dir):
        simulate_fmu(str(Path(folder) / "Plant.fmu"), fmi_type="ModelExchange", stop_time=2.4, output_interval=1e-3,
                     relative_tolerance=1e-8, input=inputs)
        runs += 1
    from cosim.exchange import ExchangeParticipant
    plant = ExchangeParticipant("Plant", Path(native_dir) / "Plant.fmu")
    plant.start(0.0, None)
    plant.set("i_v", 3e-4)
    for k in range(20):
        plant.do_step(k * 1e-3, 1e-3)
    jac = plant._jacobian(0.02, plant._x)
    assert np.all(np.isfinite(jac))
    plant.free_instance()
    from cosim.master import CoSimulation
    from cosim.participant import FmuParticipant
    from cosim.scheduled import ScheduledParticipant
    clocked = Path(fmi3_dir).parent / "fmus-fmi3-clocked"
    for spec in fmus.specs():
        if fmu_build.sampled(spec):
            CoSimulation([FmuParticipant("Reference", Path(fmi3_dir) / "Reference.fmu"),
                          ScheduledParticipant(spec.name, clocked / f"{spec.name}.fmu"),
                          FmuParticipant("Plant", Path(fmi3_dir) / "Plant.fmu")], 1e-3).run(0.5)
            runs += 1
    del ctypes
    print(f"{runs} runs (FMI 3 co-simulation, Model Exchange, Scheduled Execution loops) and a Model Exchange loop "
          "with its Jacobian: done")


if __name__ == "__main__":
    sys.exit(main())
