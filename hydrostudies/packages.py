"""The packages that ship the FMUs: SSP packages of the loops, and reference results for the FMI cross-check.

    python -m hydrostudies.packages [--out DIR] [--quiet]

From the FMUs in ``DIR`` (``python build_fmus.py`` runs this after building them):

* ``DIR/ssp/`` and ``DIR/ssp-native/``: one SSP 1.0 package per controller
  (``HydraulicServo_<controller>.ssp``: the three FMUs of the loop, their connections by name,
  the default scenario's parameters and the sample period as step size), validated against the
  SSP schema FMPy ships;
* ``DIR/cross-check/``: the native FMUs with reference results in the layout of the FMI
  cross-check (``fmus/2.0/cs/linux64/hydroservo/<version>/<Model>/``: the FMU,
  ``<Model>_in.csv`` where it has inputs, ``<Model>_ref.csv`` as FMPy simulates it from them,
  ``<Model>_ref.opt``, a ReadMe), which ``python -m fmpy.cross_check.validate_vendor_repo``
  accepts.

Each package is written again only when the bytes of the FMUs it holds changed (``DIR/.packages-digest``).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
from pathlib import Path

import fmus
from fmus.build import SETS, version
from fmus.controller import CONTROLLERS

from cosim import ssp

from .scenarios import Scenario

#: The stop time of each model's reference run (a controller's: its closed loop's first second).
CROSS_CHECK_STOP = {"Plant": 2.4, "Reference": 20.0}
CONTROLLER_STOP = 1.0
#: FMPy's cross-check runner takes at most this many output intervals: from the FMU's default step it doubles the
#: interval until they fit, and steps at it (fmpy.simulate_fmu, fmpy.cross_check).
MAX_POINTS = 1000


def cross_check_interval(spec, stop: float) -> float:
    """The output interval (and communication step) FMPy's cross-check runner uses for a run of ``stop`` s.

    Returns
    -------
    float
    """
    interval = spec.step_size
    while stop / interval > MAX_POINTS:
        interval *= 2
    return interval
STAMP = ".packages-digest"


#: The code that writes the packages: a change of it writes them again.
WRITERS = (Path(__file__), Path(ssp.__file__), Path(__file__).with_name("scenarios.py"))


def _digest(*paths: Path, extra: str = "") -> str:
    h = hashlib.sha256(extra.encode() + b"".join(w.read_bytes() for w in WRITERS))
    for path in paths:
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def write_ssps(ssp_dir: Path, fmu_dir: Path, done: dict, log=print) -> list[Path]:
    """One SSP package per controller built with the Reference and the Plant: the default (sine) scenario at the
    default sample period.  ``done`` maps each package to the digest of what it was written from.

    Returns
    -------
    list of pathlib.Path
    """
    from fmpy.ssp.ssd import read_ssd
    written = []
    for controller in CONTROLLERS.values():
        parts = [fmu_dir / f"{name}.fmu" for name in ("Reference", controller.fmu, "Plant")]
        if not all(p.is_file() for p in parts):
            continue
        path = ssp_dir / f"HydraulicServo_{controller.fmu}.ssp"
        key = str(path.relative_to(ssp_dir.parent))
        digest = _digest(*parts, extra="")
        if done.get(key) == digest and path.is_file():
            continue
        Scenario(controller.name, "sine", fmu_dir=fmu_dir).write_ssp(path)
        read_ssd(str(path), validate=True)  # against the SSP schema fmpy ships
        done[key] = digest
        if log:
            log(f"built {path}: valid")
        written.append(path)
    current = {f"HydraulicServo_{c.fmu}.ssp" for c in CONTROLLERS.values()}
    for path in sorted(ssp_dir.glob("HydraulicServo_*.ssp")):
        if path.name not in current:  # its controller's folder is gone
            path.unlink()
            done.pop(str(path.relative_to(ssp_dir.parent)), None)
            if log:
                log(f"removed {path}: its controller is no longer registered")
    return written


def cross_check_folder(root: Path, model: str) -> Path:
    """Where the cross-check tree under ``root`` keeps ``model``.

    Returns
    -------
    pathlib.Path
    """
    return root / "fmus" / "2.0" / "cs" / "linux64" / "hydroservo" / version() / model


def cross_check_inputs(model: str, fmu_dir: Path):
    """The inputs of a model's reference run: the README's staircase of valve currents for the Plant; a
    controller's measurements and references from its own closed loop (the sine scenario, with the FMUs of
    ``fmu_dir``).

    Returns
    -------
    numpy.ndarray or None
        Rows of time and inputs, with named columns; None for a model without inputs.
    """
    import numpy as np
    if model == "Plant":
        return np.genfromtxt(Path(__file__).resolve().parents[1] / "examples" / "plant_input.csv", delimiter=",",
                             names=True)
    controller = next((c for c in CONTROLLERS.values() if c.fmu == model), None)
    if controller is None:
        return None
    inputs = [v.name for v in controller.spec.of("input")]
    loop = Scenario(controller.name, "sine", t_end=CONTROLLER_STOP, fmu_dir=fmu_dir).run(record=inputs)
    table = np.zeros(len(loop.time), dtype=[("time", float)] + [(n, float) for n in inputs])
    table["time"] = loop.time
    for j, n in enumerate(inputs):
        table[n] = loop.data[:, j]
    return table


def write_cross_check(root: Path, fmu_dir: Path, done: dict, log=print) -> None:
    """The cross-check tree of the native FMUs, validated with FMPy's vendor-repository check."""
    from fmpy import simulate_fmu
    from fmpy.cross_check.validate_vendor_repo import validate_repo
    from fmpy.util import write_csv
    specs = [s for s in fmus.specs() if (fmu_dir / f"{s.name}.fmu").is_file()]
    digest = _digest(*[fmu_dir / f"{s.name}.fmu" for s in specs], extra="")
    if done.get("cross-check") == digest and root.is_dir():
        return
    shutil.rmtree(root, ignore_errors=True)
    for spec in specs:
        folder = cross_check_folder(root, spec.name)
        folder.mkdir(parents=True)
        fmu = folder / f"{spec.name}.fmu"
        shutil.copyfile(fmu_dir / f"{spec.name}.fmu", fmu)
        stop = CROSS_CHECK_STOP.get(spec.name, CONTROLLER_STOP)
        interval = cross_check_interval(spec, stop)
        inputs = cross_check_inputs(spec.name, fmu_dir)
        if inputs is not None:
            write_csv(str(folder / f"{spec.name}_in.csv"), inputs)
        (folder / f"{spec.name}_ref.opt").write_text(
            f"StartTime, 0.0\nStopTime, {stop!r}\nStepSize, {interval!r}\nRelTol, 1e-06\n")
        outputs = [v.name for v in spec.of("output")]
        result = simulate_fmu(str(fmu), stop_time=stop, step_size=interval, output_interval=interval,
                              input=inputs, output=outputs)
        write_csv(str(folder / f"{spec.name}_ref.csv"), result)
        (folder / "ReadMe.md").write_text(
            f"# {spec.name}\n\n{spec.description}.\n\nNative FMI 2.0 co-simulation FMU of hydroservo {version()} "
            f"(C, linux64 and win64 binaries, sources). `{spec.name}_ref.csv` is FMPy's simulation of the FMU "
            f"from {'`' + spec.name + '_in.csv`' if inputs is not None else 'its defaults'} with the options of "
            f"`{spec.name}_ref.opt` (communication step = output interval = StepSize); every output is "
            "recorded.\n")
    count, _, problems = validate_repo(str(root))
    if problems or count != len(specs):
        raise SystemExit(f"{root} fails FMPy's cross-check validation:\n  " + "\n  ".join(problems))
    done["cross-check"] = digest
    if log:
        log(f"built {root}: {count} FMUs, valid")


def write(out: Path, log=print) -> dict:
    """Every package from the FMUs in ``out``.

    Returns
    -------
    dict
        ``{"ssp": folder, "ssp-native": folder, "cross-check": folder}``.
    """
    out = Path(out)
    stamp = out / STAMP
    try:
        done = json.loads(stamp.read_text()) if stamp.exists() else {}
    except ValueError:
        done = {}
    folders = {"ssp": out / "ssp", "ssp-native": out / "ssp-native", "cross-check": out / "cross-check"}
    try:
        write_ssps(folders["ssp"], out / SETS["python"], done, log)
        write_ssps(folders["ssp-native"], out / SETS["native"], done, log)
        write_cross_check(folders["cross-check"], out / SETS["native"], done, log)
    finally:
        stamp.write_text(json.dumps(dict(sorted(done.items())), indent=1))
    return folders


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Write the SSP packages and the cross-check tree of built FMUs.")
    parser.add_argument("--out", type=Path, default=Path("build"), help="the build folder (default build/)")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    args = parser.parse_args(argv)
    try:
        write(args.out, log=None if args.quiet else print)
    except (RuntimeError, OSError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
