"""Build the project's FMUs into build/fmus/ and validate them.

    python build_fmus.py [--force] [--out DIR]

Each FMU is a pythonfmu co-simulation FMU bundling its wrapper script, the
shared glue ``fmus/fmu_base.py`` and the model package ``hydroservo``; the
Plant FMU also carries the plant's numba kernels compiled ahead of time, so
that it starts without numba, and the backstepping FMUs their generated laws
compiled the same way.  Its
Linux binary is the status shim (``fmus/status_shim.c``, compiled here with
the system C compiler) in front of pythonfmu's own library, so that bad
input is answered with fmi2Error.  Every FMU must pass
``fmpy.validation.validate_fmu`` with zero problems, or the build fails.

It also writes one SSP 1.0 package per controller into build/ssp/
(``HydraulicServo_<controller>.ssp``: the three FMUs of the loop, their
connections by name, the default scenario's parameters and the sample
period as step size), validated against the SSP schema that FMPy ships.

The build is skipped when a digest of every source that goes into the FMUs
matches the one stored with the last build.
"""
from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
FMU_SOURCES = ROOT / "fmus"
PACKAGE = ROOT / "hydroservo"
SHIM_SOURCE = FMU_SOURCES / "status_shim.c"
INNER_NAME = "pythonfmu-export.so"

#: FMU name -> wrapper script.
FMUS = {
    "Plant": FMU_SOURCES / "plant" / "Plant.py",
    "Reference": FMU_SOURCES / "reference" / "Reference.py",
    "PI": FMU_SOURCES / "controller" / "PI.py",
    "BS1": FMU_SOURCES / "controller" / "BS1.py",
    "BS2": FMU_SOURCES / "controller" / "BS2.py",
}


def source_digest() -> str:
    """Digest of everything an FMU is built from."""
    import pythonfmu
    h = hashlib.sha256(pythonfmu.__version__.encode())
    files = sorted(PACKAGE.rglob("*.py")) + sorted(FMU_SOURCES.rglob("*.py")) + [SHIM_SOURCE, Path(__file__)]
    for f in files:
        if "__pycache__" in f.parts:
            continue
        h.update(str(f.relative_to(ROOT)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def compile_shim(dest: Path) -> Path:
    """Compile the status shim for this platform (Linux only)."""
    import fmpy
    headers = Path(fmpy.__file__).parent / "c-code"
    cc = sysconfig.get_config_var("CC") or "cc"
    out = dest / "status_shim.so"
    cmd = cc.split() + ["-O2", "-shared", "-fPIC", f"-I{headers}", f'-DINNER_NAME="{INNER_NAME}"',
                        str(SHIM_SOURCE), "-o", str(out), "-ldl"]
    subprocess.run(cmd, check=True)
    return out


def compile_ahead(module, dest: Path) -> Path | None:
    """Compile ``module``'s numba code ahead of time (``module.compile_ahead_of_time``); None where it cannot."""
    try:
        module.compile_ahead_of_time(dest)
    except Exception as err:  # the FMU then falls back as its module describes
        print(f"warning: {module.__name__} not compiled ahead of time ({err})", file=sys.stderr)
        return None
    return next(dest.glob(f"{module.AOT_MODULE}.*"))


def patch(fmu: Path, model_identifier: str, shim: Path, extra: dict[str, Path]) -> None:
    """Put the shim in front of pythonfmu's linux64 library and add ``extra`` files to ``fmu``."""
    ours = f"binaries/linux64/{model_identifier}.so"
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == ours:
                dst.writestr(f"binaries/linux64/{INNER_NAME}", data)
                dst.write(shim, ours)
            else:
                dst.writestr(item, data)
        for arcname, path in extra.items():
            dst.write(path, arcname)
    tmp.replace(fmu)


def build(out: Path, force: bool = False) -> list[Path]:
    """Build every FMU into ``out``; return their paths."""
    from fmpy.validation import validate_fmu
    from pythonfmu.builder import FmuBuilder

    out.mkdir(parents=True, exist_ok=True)
    stamp = out / ".source-digest"
    digest = source_digest()
    paths = [out / f"{name}.fmu" for name in FMUS]
    ssps = [out.parent / "ssp" / f"HydraulicServo_{stem}.ssp" for stem in ("PI", "BS1", "BS2")]
    if not force and stamp.exists() and stamp.read_text() == digest and all(p.exists() for p in paths + ssps):
        print(f"FMUs in {out} are up to date")
        return paths
    if sys.platform != "linux":
        raise SystemExit("build_fmus.py builds Linux FMUs (the status shim is compiled for linux64)")
    for p in (str(FMU_SOURCES), str(ROOT)):
        if p not in sys.path:
            sys.path.insert(0, p)
    with tempfile.TemporaryDirectory() as tmp:
        from hydroservo import laws_aot, plant_kernels
        shim = compile_shim(Path(tmp))
        compiled = {"Plant": compile_ahead(plant_kernels, Path(tmp))}
        compiled["BS1"] = compiled["BS2"] = compile_ahead(laws_aot, Path(tmp))
        for name, script in FMUS.items():
            fmu = out / f"{name}.fmu"
            shared = [PACKAGE, FMU_SOURCES / "fmu_base.py"]
            if name.startswith("BS"):
                shared.append(FMU_SOURCES / "controller" / "backstepping_fmu.py")
            FmuBuilder.build_FMU(script, dest=fmu, project_files=shared, canGetAndSetFMUstate=True,
                                 canSerializeFMUstate=True)
            extra = {f"resources/{compiled[name].name}": compiled[name]} if compiled.get(name) else {}
            patch(fmu, name, shim, extra)
            problems = validate_fmu(str(fmu))
            if problems:
                raise SystemExit(f"{fmu} fails validation:\n  " + "\n  ".join(problems))
            print(f"built {fmu.relative_to(ROOT) if fmu.is_relative_to(ROOT) else fmu}: valid")
    write_ssps(out.parent / "ssp", out)
    stamp.write_text(digest)
    return paths


def write_ssps(ssp_dir: Path, fmu_dir: Path) -> list[Path]:
    """One SSP package per controller: the default (sine) scenario at the default sample period."""
    from cosim.scenarios import CONTROLLERS, Scenario
    from fmpy.ssp.ssd import read_ssd
    written = []
    for controller, stem in CONTROLLERS.items():
        path = Scenario(controller, "sine", fmu_dir=fmu_dir).write_ssp(ssp_dir / f"HydraulicServo_{stem}.ssp")
        read_ssd(str(path), validate=True)  # against the SSP schema fmpy ships
        print(f"built {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: valid")
        written.append(path)
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--force", action="store_true", help="rebuild even if the sources did not change")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "fmus", help="output folder")
    args = parser.parse_args(argv)
    build(args.out, force=args.force)
    return 0


if __name__ == "__main__":
    sys.exit(main())
