"""Recordings on disk: a CSV of every signal that grows as the run goes, plus a JSON sidecar.

The CSV has one row per communication point; its header names each column
``signal [unit]``.  :class:`CsvSink` writes the rows chunk by chunk while the
co-simulation runs, so memory does not grow with the run's length, and a run
that fails or is interrupted keeps every row completed before.  The JSON
sidecar (same name, ``.json``) records the scenario, the FMUs with their
GUIDs and parameters, the co-simulation settings, the versions of the
packages involved, the wall time, whether the run is complete, and if not,
why.
"""
from __future__ import annotations

import functools
import json
import os
import platform
import queue
import sys
import threading
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import numpy as np

from . import compiled

def _lock(file) -> None:
    """An exclusive lock on an open file, or OSError if another process holds one."""
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt
        msvcrt.locking(file.fileno(), msvcrt.LK_NBLCK, 1)
        return
    fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)


#: The packages whose versions a sidecar records unless told others.
PACKAGES = ("fmpy", "numpy")


@dataclass(frozen=True)
class Signal:
    """A recorded output: participant, variable name, unit, and whether it is discrete."""

    fmu: str
    name: str
    unit: str
    discrete: bool


@dataclass
class Recording:
    """Signals at the communication points (row k at ``time[k]``)."""

    time: np.ndarray
    signals: list[Signal]
    data: np.ndarray
    metadata: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        """The column of a signal, by ``name`` or ``"FMU.name"``.

        Returns
        -------
        numpy.ndarray
        """
        matches = [j for j, s in enumerate(self.signals) if name in (s.name, f"{s.fmu}.{s.name}")]
        if len(matches) != 1:
            raise KeyError(f"{name!r} names {len(matches)} recorded signals")
        return self.data[:, matches[0]]

    def names(self) -> list[str]:
        """Column names: the signal name, qualified by the participant where two share it.

        Returns
        -------
        list of str
        """
        return column_names(self.signals)


def column_names(signals) -> list[str]:
    """Column names of ``signals``: the signal name, qualified by its participant where two share it.

    Returns
    -------
    list of str
    """
    counts = {}
    for s in signals:
        counts[s.name] = counts.get(s.name, 0) + 1
    return [s.name if counts[s.name] == 1 else f"{s.fmu}.{s.name}" for s in signals]


def package_versions(packages=PACKAGES) -> dict[str, str]:
    """Python, the platform and the versions of ``packages``.

    Returns
    -------
    dict
    """
    return {"python": sys.version.split()[0], "platform": _platform(), **{name: _version(name) for name in packages}}


@functools.cache
def _platform() -> str:
    return platform.platform()


@functools.cache
def _version(name: str) -> str:
    """A package's version, looked up once a process (each lookup scans the installed distributions: some
    milliseconds, and every sidecar of a comparison asks for six)."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def check_writable(path: Path) -> None:
    """Raise OSError naming the problem if a file cannot be written at ``path``."""
    path = Path(path)
    parent = path.parent
    for ancestor in [parent, *parent.parents]:
        if ancestor.exists():
            if not ancestor.is_dir():
                raise NotADirectoryError(f"cannot write {path}: {ancestor} is a file, not a folder")
            break
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OSError(f"cannot create the folder {parent} for {path.name}: {err.strerror or err}") from None
    if path.is_dir():
        raise IsADirectoryError(f"cannot write {path}: it is a folder")
    try:
        with open(path, "a"):
            pass
    except OSError as err:
        raise OSError(f"cannot write {path}: {err.strerror or err}") from None


class CsvSink:
    """Writes the rows of a run to ``path`` as they come, and the sidecar when it ends.

    The rows are formatted and written by a thread of the sink's own while the master steps on (the
    compiled formatter and the file's writes release the GIL): writing every signal costs about 1.5 times
    the closed loop itself, which it then overlaps on a second core.  At most :attr:`QUEUE` blocks of rows
    wait for it; :meth:`close` writes what waits before the sidecar, whichever way the run ended.

    Parameters
    ----------
    path : path
        The CSV; its folder is created, and an unwritable place is an error at once,
        before the run starts.
    scenario : dict, optional
        What the sidecar records as the scenario.
    packages : sequence of str
        The packages whose versions the sidecar records.
    """

    #: Blocks of rows handed over and not yet written, at most (then the master waits for the writer).
    QUEUE = 2

    def __init__(self, path: Path, scenario: dict | None = None, packages=PACKAGES):
        self.path = Path(path)
        self.scenario = scenario or {}
        self.packages = tuple(packages)
        check_writable(self.path)
        self.rows = 0
        self._writer, self._queue, self._failed = None, None, None
        self._whole = 0  # the CSV's length up to its last whole row: a failed write (a full disk) is cut back to it
        # the CSV is locked from now until its sidecar is written: two runs on one file never mix their rows.
        # Unbuffered: each block goes to the file in one write whose failure leaves no buffer behind
        self._file = open(self.path, "ab", buffering=0)
        try:
            _lock(self._file)
        except OSError:
            self._file.close()
            self._file = None
            raise OSError(f"cannot write {self.path}: another run is writing it") from None

    def open(self, signals, meta) -> None:
        """Start the CSV with its header, and its writer."""
        self.signals = list(signals)
        self._file.seek(0)
        self._file.truncate()
        names = column_names(self.signals)
        header = ",".join(["time [s]"] + [f"{n} [{s.unit}]" for n, s in zip(names, self.signals)]) + "\n"
        # written at once: a run whose process dies then (a foreign FMU's crash) still leaves a valid CSV
        self._write_whole(header.encode())
        # and a sidecar that says the run has not ended: whatever becomes of the process or the disk, one is there
        write_sidecar(self.path, self.signals, meta, self.scenario,
                      "the run did not end: it is running, or its process died", packages=self.packages)
        self._queue = queue.Queue(maxsize=self.QUEUE)
        self._writer = threading.Thread(target=self._write_blocks, name=f"CsvSink {self.path.name}", daemon=True)
        self._writer.start()

    def write(self, times, rows) -> None:
        """Hand rows to the writer (copies: the master's buffer is reused).

        Each number is written as Python's ``repr`` writes it (the shortest text that reads back
        as the same double), by the compiled formatter: a tenth of the cost of ``repr``; each block
        is flushed once written, so that a crash keeps it.  An error of the writer (a full disk) is
        raised here, at the next block, and by :meth:`close`.
        """
        if self._failed is not None:
            raise self._failed_error()
        self._queue.put((np.array(times, dtype=float), np.array(rows, dtype=float)))

    def _write_whole(self, data: bytes) -> None:
        """Write ``data`` whole, or cut the file back to its last whole row and raise."""
        view = memoryview(data)
        try:
            while view:
                view = view[self._file.write(view):]  # a raw file's write may take part of it
        except OSError:
            try:
                os.ftruncate(self._file.fileno(), self._whole)  # the torn row goes: the CSV ends with its last whole row
            except OSError:
                pass  # a file that cannot be cut (a device): what it holds stays
            raise
        self._whole += len(data)

    def _failed_error(self) -> OSError:
        err = self._failed
        why = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        return OSError(f"writing {self.path} failed after {self.rows} rows: {why} (the rows written whole are kept)")

    def _write_blocks(self) -> None:
        while True:
            block = self._queue.get()
            if block is None:
                return
            if self._failed is not None:
                continue  # the run is ending with the error: what waits is dropped
            times, rows = block
            try:
                for first in range(0, len(times), 4096):  # the text of 4096 rows at a time: memory stays small
                    part = slice(first, first + 4096)
                    self._write_whole(compiled.format_rows(times[part], rows[part]))
                    self.rows += len(times[part])
            except Exception as err:  # noqa: BLE001 (handed to the master's thread, raised there)
                self._failed = err

    def _finish(self) -> None:
        """Every block handed over written (or the writer's error kept), the writer ended."""
        if self._writer is not None:
            self._queue.put(None)
            self._writer.join()
            self._writer = None

    def close(self, meta, error) -> None:
        """Write what waits, then the sidecar (complete, or the error that ended the run), and close the CSV,
        which ends its lock.  An error of the writer is raised after the sidecar has recorded it (unless the run
        ended with an error of its own, which the master raises)."""
        self._finish()
        own = error
        if self._failed is not None and error is None:
            error = str(self._failed_error())
        try:
            write_sidecar(self.path, self.signals, meta, self.scenario, error, packages=self.packages)
        except OSError:
            if self._failed is None and own is None:
                raise
            # the disk that failed the rows fails the sidecar too: the one written at the start stays, and says
            # the run did not end
        finally:
            if self._file is not None:
                self._file.close()
                self._file = None
        if self._failed is not None and own is None:
            raise self._failed_error() from self._failed

    def __del__(self):
        writer = getattr(self, "_writer", None)
        if writer is not None:  # never closed (its run never started): the writer stops, nothing waits for it
            try:
                self._queue.put_nowait(None)
            except queue.Full:
                pass
        if getattr(self, "_file", None) is not None:
            self._file.close()


def write_sidecar(csv_path: Path, signals, meta: dict, scenario: dict | None = None, error: str | None = None,
                  summary: dict | None = None, packages=PACKAGES) -> Path:
    """Write the JSON sidecar of the recording ``csv_path``.

    Returns
    -------
    pathlib.Path
    """
    names = column_names(signals)
    sidecar = {
        "scenario": scenario or {},
        "written": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "complete": error is None,
        "error": error,
        "summary": summary or {},
        "signals": [{"column": n, "fmu": s.fmu, "name": s.name, "unit": s.unit, "discrete": s.discrete}
                    for n, s in zip(names, signals)],
        "cosimulation": meta,
        "versions": package_versions(packages),
    }
    json_path = Path(csv_path).with_suffix(".json")
    _replace(json_path, json.dumps(sidecar, indent=2, default=_jsonable))
    return json_path


def _replace(path: Path, text: str) -> None:
    """``path`` holds ``text``, written whole beside it and moved over it: a write that fails (a full disk)
    leaves the file as it was."""
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        part.write_text(text)
        os.replace(part, path)
    except OSError as err:
        part.unlink(missing_ok=True)
        raise OSError(f"cannot write {path}: {err.strerror or err}") from None


def add_summary(csv_path: Path, summary: dict) -> None:
    """Add ``summary`` to the sidecar of ``csv_path``."""
    json_path = Path(csv_path).with_suffix(".json")
    sidecar = json.loads(json_path.read_text())
    sidecar["summary"] = summary
    _replace(json_path, json.dumps(sidecar, indent=2, default=_jsonable))


def write(recording: Recording, csv_path: Path, scenario: dict | None = None, error: str | None = None,
          summary: dict | None = None, packages=PACKAGES) -> tuple[Path, Path]:
    """Write a recording held in memory to ``csv_path`` and its sidecar.

    Returns
    -------
    tuple of pathlib.Path
        The CSV and the sidecar.
    """
    sink = CsvSink(csv_path, scenario, packages)
    sink.open(recording.signals, recording.metadata)
    sink.write(recording.time, recording.data)
    sink._finish()
    if sink._failed is not None:
        raise sink._failed_error()
    json_path = write_sidecar(csv_path, recording.signals, recording.metadata, scenario, error, summary, packages)
    sink._file.close()
    sink._file = None
    return Path(csv_path), json_path


def read(csv_path: Path) -> Recording:
    """Read a recording written by :class:`CsvSink` or :func:`write`.

    Returns
    -------
    Recording
    """
    csv_path = Path(csv_path)
    sidecar = json.loads(csv_path.with_suffix(".json").read_text())
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
    signals = [Signal(s["fmu"], s["name"], s["unit"], s["discrete"]) for s in sidecar["signals"]]
    if table.size == 0:
        table = np.zeros((0, len(signals) + 1))
    return Recording(table[:, 0], signals, table[:, 1:], sidecar["cosimulation"])


def _jsonable(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")
