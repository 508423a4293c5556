"""Figures of a run: tracking, tracking error and valve input (like the paper's figures 5 to 10)."""
from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cosim.recording import Recording  # noqa: E402


def plot_run(recording: Recording, out_dir: Path, label: str) -> list[Path]:
    """Write ``<label>_tracking.png``, ``<label>_error.png`` and ``<label>_input.png``.

    Returns
    -------
    list of pathlib.Path
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = recording.time
    y_r, y = recording["y_r"], recording["y"]
    paths = []

    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(*_envelope(t, 1e3 * y_r), "k--", lw=1.0, label="reference $y_r$")
    ax.plot(*_envelope(t, 1e3 * y), "b-", lw=1.0, label="position $y$")
    ax.set(xlabel="time [s]", ylabel="position [mm]", title=f"{label}: position tracking")
    ax.legend(loc="upper right")
    paths.append(_save(fig, out_dir / f"{label}_tracking.png"))

    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(*_envelope(t, 1e3 * (y_r - y)), "r-", lw=1.0)
    ax.set(xlabel="time [s]", ylabel="$y_r - y$ [mm]", title=f"{label}: tracking error")
    paths.append(_save(fig, out_dir / f"{label}_error.png"))

    fig, ax = plt.subplots(figsize=(7, 3.2))
    if "x_v" in [s.name for s in recording.signals]:  # a foreign plant may not give its spool's position
        ax.plot(*_envelope(t, 1e3 * recording["x_v"]), "g-", lw=1.0, label="spool opening $x_v$ [mm]")
    ax.plot(*_envelope(t, 1e3 * recording["i_v"]), "m:", lw=1.0, label="valve current $i_v$ [mA]")
    ax.set(xlabel="time [s]", ylabel="[mm], [mA]", title=f"{label}: valve input")
    ax.legend(loc="upper right")
    paths.append(_save(fig, out_dir / f"{label}_input.png"))
    return paths


#: Columns of a figure's width the envelope keeps two points for (the axes span some 730 pixels at 120 dpi).
COLUMNS = 1500


def _envelope(t, y, columns: int = COLUMNS):
    """The points a line needs at the figure's resolution: in each of ``columns`` slices of the run, its smallest
    and its largest value, in the order they came (peaks, chatter and limit cycles drawn as the full line draws
    them), with the first and last points kept.  A run of 20,000 points draws in a seventh of the time.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    n = len(t)
    if n <= 2 * columns:
        return t, y
    starts = np.linspace(0, n, columns + 1).astype(int)[:-1]
    low = np.array([s + np.argmin(y[s:e]) for s, e in zip(starts, np.append(starts[1:], n))])
    high = np.array([s + np.argmax(y[s:e]) for s, e in zip(starts, np.append(starts[1:], n))])
    keep = np.unique(np.concatenate(([0, n - 1], low, high)))
    return t[keep], y[keep]


#: The margins of a run's figure (7 x 3.2 in, one axes, its labels and title), as tight_layout gives them: fixed,
#: because tight_layout draws the figure once more to measure its texts (40 % of a figure's time).
MARGINS = dict(left=0.135, right=0.979, bottom=0.183, top=0.886)


def _save(fig, path: Path) -> Path:
    fig.subplots_adjust(**MARGINS)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
