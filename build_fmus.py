"""Build the project's FMUs, the four sets, and the packages that ship them.

    python build_fmus.py [--force] [--out DIR]

1. the four FMU sets of every model, each FMU validated: ``DIR/fmus-native/`` (FMI 2.0,
   the Plant also Model Exchange), ``DIR/fmus-fmi3/`` (FMI 3.0), ``DIR/fmus-fmi3-clocked/`` (FMI 3.0
   Scheduled Execution of the controllers and the Reference) and ``DIR/fmus/`` (pythonfmu) (:mod:`fmus.build`: per model, rebuilt only where its sources changed);
2. ``DIR/ssp/``, ``DIR/ssp-native/`` and ``DIR/cross-check/``: the SSP packages of the loops
   and the reference results in the FMI cross-check's layout, written by the studies
   (``python -m hydrostudies.packages``, run here as a command: this orchestrator imports
   nothing of the studies).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

from fmus import build as fmu_build  # noqa: E402

DEFAULT_OUT = ROOT / "build"


def build(out: Path = DEFAULT_OUT, force: bool = False, quiet: bool = False) -> dict:
    """The four FMU sets, then the packages, into ``out``.

    Returns
    -------
    dict
        ``{"python": folder, "native": folder, "ssp": folder, "ssp-native": folder, "cross-check": folder}``.
    """
    out = Path(out)
    folders = fmu_build.build(out, force=force, log=None if quiet else print)
    command = [sys.executable, "-m", "hydrostudies.packages", "--out", str(out)] + (["--quiet"] if quiet else [])
    result = subprocess.run(command, cwd=ROOT, capture_output=quiet, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"writing the packages failed: {(result.stderr or '').strip().splitlines()[-1:]}")
    return {**folders, "ssp": out / "ssp", "ssp-native": out / "ssp-native", "cross-check": out / "cross-check"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--force", action="store_true",
                        help="rebuild even if the sources did not change, every object compiled anew")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default build/)")
    args = parser.parse_args(argv)
    try:
        build(args.out, force=args.force)
    except (RuntimeError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
