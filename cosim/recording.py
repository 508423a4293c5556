"""Writing and reading recordings: a CSV of every signal plus a JSON sidecar.

The CSV has one row per communication point; its header names each column
``signal [unit]``.  The JSON sidecar (same name, ``.json``) records the
scenario, the FMUs with their GUIDs and parameters, the co-simulation
settings, the versions of the packages involved, the wall time, and, for a
run that failed, the error.
"""
from __future__ import annotations

import csv
import json
import platform
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import numpy as np

from .master import Recording, Signal

PACKAGES = ("hydroservo", "fmpy", "pythonfmu", "numpy", "scipy", "numba", "matplotlib")


def package_versions() -> dict[str, str]:
    versions = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def write(recording: Recording, csv_path: Path, scenario: dict | None = None, error: str | None = None,
          summary: dict | None = None) -> tuple[Path, Path]:
    """Write ``recording`` to ``csv_path`` and its sidecar; return both paths."""
    csv_path = Path(csv_path)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    names = recording.names()
    header = ["time [s]"] + [f"{n} [{s.unit}]" for n, s in zip(names, recording.signals)]
    with open(csv_path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        block = np.column_stack([recording.time, recording.data])
        writer.writerows(block.tolist())
    sidecar = {
        "scenario": scenario or {},
        "written": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "complete": error is None,
        "error": error,
        "summary": summary or {},
        "signals": [{"column": n, "fmu": s.fmu, "name": s.name, "unit": s.unit, "discrete": s.discrete}
                    for n, s in zip(names, recording.signals)],
        "cosimulation": recording.metadata,
        "versions": package_versions(),
    }
    json_path = csv_path.with_suffix(".json")
    json_path.write_text(json.dumps(sidecar, indent=2, default=_jsonable))
    return csv_path, json_path


def read(csv_path: Path) -> Recording:
    """Read a recording written by :func:`write`."""
    csv_path = Path(csv_path)
    sidecar = json.loads(csv_path.with_suffix(".json").read_text())
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
    signals = [Signal(s["fmu"], s["name"], s["unit"], s["discrete"]) for s in sidecar["signals"]]
    return Recording(table[:, 0], signals, table[:, 1:], sidecar["cosimulation"])


def _jsonable(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")
