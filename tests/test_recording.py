"""The CSV's compiled number formatter writes what Python's repr writes, and a recording reads back exactly."""
import math
import random
import struct

import numpy as np
import pytest

from cosim import compiled, shortest
from cosim.recording import CsvSink, Signal, read


def _doubles(seed: int, n: int) -> list[float]:
    rng = random.Random(seed)
    values = [struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0] for _ in range(n)]  # every exponent
    values += [rng.randint(-10 ** 6, 10 ** 6) / 2 ** rng.randint(0, 40) for _ in range(n // 4)]  # ties of halves
    values += [float(rng.randint(0, 10 ** 17)) for _ in range(n // 8)]  # whole numbers on both sides of 2**53
    values += [round(rng.uniform(-100, 100), rng.randint(0, 12)) for _ in range(n // 4)]  # short decimals
    values += [2.0 ** e for e in range(-1074, 1024)] + [-(2.0 ** e) for e in range(-1074, 1024, 7)]
    values += [0.0, -0.0, math.inf, -math.inf, 5e-324, 2.2250738585072014e-308, 2.225073858507201e-308,
               1.7976931348623157e308, 1e-4, 9.999999999999999e-05, 1e16, 9999999999999998.0, 1e15, 0.1, 1 / 3]
    return [v for v in values if not math.isnan(v)]


def test_every_number_is_written_as_repr_writes_it():
    values = _doubles(7, 60000)
    wrong = [(v, compiled.format_number(v)) for v in values if compiled.format_number(v) != repr(v)]
    assert not wrong, f"{len(wrong)} of {len(values)} differ from repr, e.g. {wrong[:3]}"
    assert compiled.format_number(math.nan) == "nan"


def test_rows_are_the_text_of_repr_joined_by_commas():
    rng = np.random.default_rng(3)
    rows = rng.standard_normal((300, 7)) * 10.0 ** rng.integers(-12, 18, (300, 7))
    times = np.arange(300) * 1e-3
    expected = "".join(",".join(map(repr, r)) + "\n" for r in np.column_stack([times, rows]).tolist())
    assert bytes(compiled.format_rows(times, rows)) == expected.encode()
    assert bytes(compiled.format_rows(times[:0], rows[:0])) == b""
    with pytest.raises(ValueError, match="3 times for 2 rows"):
        compiled.format_rows(times[:3], rows[:2])


def test_the_tables_are_ryus_definition():
    for q in (0, 1, 22, 100, shortest.POW5_INV_TABLE_SIZE - 1):
        m = shortest.pow5_inv_split(q)
        assert m.bit_length() <= 128 and (m - 1) * 5 ** q <= 2 ** (shortest.pow5bits(q) - 1 + 125) < m * 5 ** q
    for i in (1, 55, shortest.POW5_TABLE_SIZE - 1):
        assert shortest.pow5_split(i).bit_length() == 125
    assert "CS_POW5_INV_SPLIT[342][2]" in shortest.header()


def test_a_recording_reads_back_to_the_bit(tmp_path):
    rng = np.random.default_rng(5)
    rows = rng.standard_normal((5000, 3)) * [1e-9, 1.0, 1e7]
    times = np.arange(5000) * 1e-3
    sink = CsvSink(tmp_path / "run.csv")
    signals = [Signal("P", f"s{k}", "m", False) for k in range(3)]
    sink.open(signals, {})
    sink.write(times, rows)
    sink.close({}, None)
    recording = read(tmp_path / "run.csv")
    assert np.array_equal(recording.time, times)
    for k in range(3):
        assert np.array_equal(recording[f"s{k}"], rows[:, k])


class _FullDisk:
    """A file that takes ``room`` bytes and then fails as a full disk does."""

    def __init__(self, file, room):
        self.file, self.room = file, room

    def write(self, data):
        if self.room == 0:
            raise OSError(28, "No space left on device")
        part = bytes(data[:self.room])  # as a disk that fills: part of the write, then the error
        self.room -= len(part)
        return self.file.write(part)

    def __getattr__(self, name):
        return getattr(self.file, name)


def test_the_writer_thread_writes_every_block_in_order_and_its_failure_is_raised_after_the_sidecar(tmp_path):
    import json
    signals = [Signal("P", "s", "m", False)]
    sink = CsvSink(tmp_path / "run.csv")
    sink.open(signals, {})
    for k in range(50):  # more blocks than wait at once: the master waits for the writer, nothing is dropped
        sink.write(np.arange(k * 10, k * 10 + 10) * 1e-3, np.arange(k * 10, k * 10 + 10, dtype=float)[:, None])
    sink.close({}, None)
    assert np.array_equal(read(tmp_path / "run.csv")["s"], np.arange(500.0)) and sink.rows == 500

    sink = CsvSink(tmp_path / "full.csv")
    sink.open(signals, {})
    sink._file = _FullDisk(sink._file, 200)
    rows = np.arange(10, dtype=float)[:, None]
    sink.write(rows[:, 0] * 1e-3, rows)  # its text fits
    sink.write(rows[:, 0] * 1e-3 + 0.01, rows)  # its text does not: the writer fails with it
    with pytest.raises(OSError, match=r"writing .*full.csv failed after 10 rows: No space left"):
        sink.close({}, None)
    sidecar = json.loads((tmp_path / "full.json").read_text())
    assert not sidecar["complete"] and "No space left" in sidecar["error"]
    assert np.array_equal(read(tmp_path / "full.csv")["s"], np.arange(10.0))  # what fitted whole is kept
    assert (tmp_path / "full.csv").read_text().endswith("\n")  # the part of the next block that fitted is cut
