"""BS2OF's holds with the sensor models on (issue 21, target 3), measured beside BS1 and BS2 (not a test): the
piston's RMS velocity in the last second of each hold of the point-to-point reference, and the RMS
sample-to-sample step of the command in those seconds.

    python benchmarks/bs2of_holds.py
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from fmus.plant import SENSORS  # noqa: E402
from hydrostudies.scenarios import Scenario  # noqa: E402


def holds(t, v_r, window=1.0):
    """The last ``window`` seconds of each hold (y_r' exactly 0 for at least that long)."""
    mask = np.zeros(len(t), dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], (v_r == 0.0).astype(np.int8), [0]))))
    for start, stop in zip(edges[::2], edges[1::2]):
        if t[stop - 1] - t[start] >= window:
            mask[start:stop] |= t[start:stop] > t[stop - 1] - window
    return mask


def measure(controller: str, sensors: bool) -> tuple[float, float]:
    parameters = {"Plant": {"sensors": SENSORS.value("modelled")}} if sensors else {}
    rec = Scenario(controller, "step", engine="core", parameters=parameters).run()
    t = rec.time
    mask = holds(t, rec["y_r_d1"]) & (t > 1.0)
    steps = np.diff(rec["i_v"], prepend=rec["i_v"][0])
    return float(np.sqrt(np.mean(rec["v"][mask] ** 2))), float(np.sqrt(np.mean(steps[mask] ** 2)))


def main() -> None:
    print("point-to-point, last second of each hold: piston velocity RMS [mm/s], command step RMS [mA]")
    for sensors in (False, True):
        print("with the sensor models" if sensors else "ideal sensors")
        for c in ("bs1", "bs2", "bs2of"):
            v, di = measure(c, sensors)
            print(f"  {c.upper():6} {1e3 * v:9.4f} mm/s {1e3 * di:9.4f} mA")


if __name__ == "__main__":
    main()
