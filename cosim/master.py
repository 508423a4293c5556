"""A fixed-step co-simulation master for FMI 2.0 and 3.0 co-simulation FMUs, mixed in one loop.

The master knows FMUs and signal names, nothing of what they model:

* every input is connected to the one output of another participant that has
  the same name (an input with no such output keeps its start value; an
  input with two candidate outputs is an error);
* all participants advance with one fixed communication step, in a fixed order;
* every output of every participant is recorded at every communication point.

A participant is an FMU (:class:`cosim.participant.FmuParticipant`) or anything
that keeps the contract :class:`cosim.participant.Participant` states (a name,
its signals, its life cycle, the addresses of its fmi2SetReal, fmi2GetReal and
fmi2DoStep, its last error).  The stepping loop itself is compiled (``cosim/stepper.c``) and runs chunk by
chunk; between chunks the master hands the rows to its sinks (a CSV that
grows as the run goes, :mod:`cosim.recording`), reports progress and notices
an interrupt.

Coupling schemes
----------------
``"gauss-seidel"`` (default) steps the participants in the order given.  A
participant's inputs take the values its sources had at the start of the
step, with one exception: an output declared ``variability="discrete"`` by a
participant earlier in the order (a sampled controller's zero-order-held
command, computed in its ``doStep`` from its inputs at the start of the step)
takes effect in the same step.  For the order reference, controller, plant
this is the usual sampled-data loop with zero computation delay.

``"jacobi"`` steps every participant on the values of the previous
communication point, as parallel masters do (libcosim's fixed-step algorithm
among them); the sampled command then reaches the plant one step later.

Recording
---------
Row k holds the signals at t_k.  A discrete output is recorded at the
communication point from which it drives its consumers (in Gauss-Seidel the
command computed at t_k is in row k; the last row repeats the held value).
"""
from __future__ import annotations

import ctypes
import signal
import threading
import time

import numpy as np

from . import compiled
from .participant import ABI_CLOCKED, ABI_FMI2, ABI_FMI3, STATUS, CoSimulationError, Interrupted, Participant
from .recording import Recording, Signal

SCHEMES = ("gauss-seidel", "jacobi")
CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
#: the same calls of an FMI 3 participant (ABI_FMI3), and of one its clock drives (ABI_CLOCKED)
CALLS3 = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")
CALLS_SCHEDULED = ("fmi3SetFloat64", "fmi3ActivateModelPartition", "fmi3GetFloat64")
#: the calls' names for each ABI, for the messages of a run that stopped
CALLS_OF = {ABI_FMI2: CALLS, ABI_FMI3: CALLS3, ABI_CLOCKED: CALLS_SCHEDULED}


def connect_by_name(signatures):
    """Connections between participants by signal name.

    Parameters
    ----------
    signatures : list of (instance, output names, input names)

    Returns
    -------
    connections : list of (source, output, target, input)
    unconnected : list of str
        Inputs with no source, as "instance.input".
    """
    by_name = {}
    for instance, outputs, _ in signatures:
        for name in outputs:
            by_name.setdefault(name, []).append(instance)
    connections, unconnected = [], []
    for instance, _, inputs in signatures:
        for name in inputs:
            sources = [src for src in by_name.get(name, []) if src != instance]
            if not sources:
                unconnected.append(f"{instance}.{name}")
            elif len(sources) > 1:
                raise ValueError(f"input {instance}.{name} matches outputs of {sources}")
            else:
                connections.append((sources[0], name, instance, name))
    return connections, unconnected


class _Participant(ctypes.Structure):
    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("n_inputs", ctypes.c_int64), ("input_vr", ctypes.c_void_p),
                ("input_column", ctypes.c_void_p), ("n_outputs", ctypes.c_int64), ("output_vr", ctypes.c_void_p),
                ("output_column", ctypes.c_int64), ("n_discrete", ctypes.c_int64), ("discrete_column", ctypes.c_void_p),
                ("abi", ctypes.c_int64), ("clock", ctypes.c_int64), ("output_columns", ctypes.c_void_p),
                ("input_scale", ctypes.c_void_p), ("output_scale", ctypes.c_void_p)]


#: Wall time the master aims at per chunk: short enough for progress and Ctrl-C, long enough to cost nothing.
CHUNK_SECONDS = 0.2
#: Most communication steps per chunk: the chunk's rows are all the master holds of a run (a few MB),
#: whatever the run's length.
MAX_CHUNK = 8192


class CoSimulation:
    """Participants connected by signal name, stepped together at a fixed rate.

    Parameters
    ----------
    participants : list
        Participants (:class:`cosim.participant.Participant`), in stepping order.
    step_size : float
        Communication step [s], > 0, a whole number of nanoseconds.
    scheme : {"gauss-seidel", "jacobi"}
        Coupling scheme (see the module docstring).
    """

    def __init__(self, participants: list, step_size: float, scheme: str = "gauss-seidel"):
        if not (step_size > 0.0 and np.isfinite(step_size)):
            raise ValueError(f"step size {step_size} s must be a positive number")
        if scheme not in SCHEMES:
            raise ValueError(f"scheme {scheme!r} is not one of {SCHEMES}")
        names = [s.name for s in participants]
        if len(set(names)) != len(names):
            raise ValueError(f"FMU instance names {names} are not unique")
        self.participants, self.step_size, self.scheme = participants, float(step_size), scheme
        self.signals: list[Signal] = []
        self._outputs, self._inputs, self._first_column = {}, {}, {}
        column = {}
        for s in participants:
            self._first_column[s.name] = len(self.signals)
            self._outputs[s.name] = s.output_signals()
            self._inputs[s.name] = s.input_signals()
            for port in self._outputs[s.name]:
                column[(s.name, port.name)] = len(self.signals)
                self.signals.append(Signal(s.name, port.name, port.unit, port.discrete))
        # (source, output, destination, input)
        self.connections, self.unconnected = connect_by_name(
            [(s.name, [p.name for p in self._outputs[s.name]], [p.name for p in self._inputs[s.name]])
             for s in participants])
        # destination -> (input vrs, source columns, input scales: the participant's value per connection's)
        self._wiring = {s.name: ([], [], []) for s in participants}
        for source, output, target, input_ in self.connections:
            port = next(p for p in self._inputs[target] if p.name == input_)
            self._wiring[target][0].append(port.value_reference)
            self._wiring[target][1].append(column[(source, output)])
            self._wiring[target][2].append(1.0 / getattr(port, "scale", 1.0))

    def grid(self, t_end: float, t_start: float = 0.0) -> tuple[int, int, int]:
        """(n_steps, t_start in ns, step in ns) of a run: communication points on whole nanoseconds.

        Returns
        -------
        tuple of int
        """
        h = self.step_size
        n_steps = int(round((t_end - t_start) / h))
        if n_steps < 1 or abs(t_start + n_steps * h - t_end) > 1e-9 * max(1.0, abs(t_end)):
            raise ValueError(f"the run of {t_end - t_start} s is not a whole number (>= 1) of steps of {h} s")
        h_ns, t0_ns = round(h * 1e9), round(t_start * 1e9)
        if abs(h_ns - h * 1e9) > 1e-6 * h * 1e9 or h_ns < 1:
            raise ValueError(f"step size {h} s is not a whole number of nanoseconds")
        return n_steps, t0_ns, h_ns

    def run(self, t_end: float, t_start: float = 0.0, record=None, sinks=(), progress=None,
            start: bool = True, free: bool = True) -> Recording:
        """Simulate from ``t_start`` to ``t_end``.

        Parameters
        ----------
        record : list of str, optional
            The signals (names or "FMU.name") the returned recording keeps; all by default,
            none with ``()``: then it keeps no rows at all, only the metadata (the sinks still
            get every row of every signal).  Each step reads from the participants only what
            is kept, what is connected to an input and what the sinks read: the other outputs
            are left unread, which costs nothing to a run that needs them not.
        sinks : sequence
            Objects with ``open(signals, metadata)``, ``write(times, rows)`` and
            ``close(metadata, error)`` that receive the rows as the run goes.  A sink whose
            ``write`` returns True ends the run there (a monitor that has seen enough): the
            recording then ends early, its metadata's ``stopped`` names the sink's class.
            A sink with an attribute ``reads`` (signal names, or "FMU.name") is given rows
            whose other columns are NaN (unless another sink or the recording needs them); a
            sink without one gets every signal.
        progress : callable, optional
            ``progress(steps done, steps)`` between chunks.
        start : bool
            Start (instantiate and initialise) the participants; False for participants that
            were started already (reset and reused between runs).
        free : bool
            Free the participants when the run ends; False keeps them for another run.

        Returns
        -------
        Recording
            The signals kept, at every communication point.

        Raises
        ------
        CoSimulationError
            A participant refused a call; its ``recording`` holds the rows completed before.
        Interrupted
            Ctrl-C during the run, with the rows completed before.
        """
        n_steps, t0_ns, h_ns = self.grid(t_end, t_start)
        keep = self._kept_columns(record)
        meta = self._metadata(self.participants, t_start, t_end)
        # only what is kept grows with the run: the sinks take every row as it comes
        kept = _Columns(len(keep))
        self._written = 0  # rows final and handed to the sinks
        self._stopped = None  # the sink that ended the run early
        wall0 = time.perf_counter()
        opened = []
        interrupt = _InterruptFlag()

        def recording() -> Recording:
            times, data = kept.arrays()
            m = dict(meta, wall_time=time.perf_counter() - wall0, completed_steps=max(self._written - 1, 0))
            if self._stopped:
                m["stopped"] = self._stopped
            return Recording(times, [self.signals[j] for j in keep], data, m)

        try:
            for sink in sinks:
                sink.open(self.signals, meta)
                opened.append(sink)
            if start:
                for s in self.participants:
                    _start(s, t_start, t_end)
            self._check_clocks(self.participants, t_start)
            row0 = self._first_row(self.participants, t_start)
            with interrupt:
                self._loop(n_steps, t0_ns, h_ns, row0, keep, kept, opened, progress, interrupt)
        except CoSimulationError as err:
            err.recording = recording()
            _close(opened, err.recording.metadata, str(err))
            raise
        except OSError as err:  # a sink could not write (a full disk): every sink closes with the error recorded
            _close(opened, recording().metadata, str(err))
            raise
        except KeyboardInterrupt:
            rec = recording()
            t = (t0_ns + h_ns * max(self._written - 1, 0)) / 1e9  # the last communication point of the rows kept
            by = "the user" if interrupt.signal in (None, signal.SIGINT) else signal.Signals(interrupt.signal).name
            err = Interrupted("master", t, f"interrupted by {by}", rec)
            err.signal = interrupt.signal or signal.SIGINT
            _close(opened, rec.metadata, str(err))
            raise err from None
        finally:
            if free:
                for s in self.participants:
                    s.free_instance()
        result = recording()
        _close(opened, result.metadata, None)
        return result

    def run_lanes(self, lanes: list, t_end: float, t_start: float = 0.0, record=None, progress=None) -> list:
        """Run several loops of this co-simulation's structure at once, in lockstep, each on its own instances:
        what :meth:`run` would give for each, to the bit.

        A participant whose instances offer a batched step (``stepper_lanes()``: the address of a function that
        steps several of them from one communication point, a core library's ``hs_do_step_lanes``) steps every
        live lane in one call; the others lane by lane.  A lane that fails stops where it failed; the others go
        on.  The participants must be started; they are not freed.

        Parameters
        ----------
        lanes : list of list
            Each lane's participants, in this co-simulation's order, with its names and signals (the first may
            be :attr:`participants` itself).
        record : list of str, optional
            The signals each recording keeps (as :meth:`run` takes them; no sinks).
        progress : callable, optional
            ``progress(steps done, steps)`` between chunks.

        Returns
        -------
        list
            Per lane, its :class:`Recording`, or the :class:`CoSimulationError` that ended it (its ``recording``
            the rows before).

        Raises
        ------
        KeyboardInterrupt
            Ctrl-C (between chunks).
        """
        n_steps, t0_ns, h_ns = self.grid(t_end, t_start)
        keep = self._kept_columns(record)
        names = [s.name for s in self.participants]
        for lane in lanes:
            if [s.name for s in lane] != names:
                raise ValueError(f"a lane's participants {[s.name for s in lane]} are not this co-simulation's {names}")
        gauss_seidel = self.scheme == "gauss-seidel"
        n_lanes, n_columns, n_participants = len(lanes), len(self.signals), len(self.participants)
        read = self._read_columns(keep, ())
        stepped, arrays, largest = self._stepped(read, gauss_seidel)
        components = (ctypes.c_void_p * max(n_participants * n_lanes, 1))()
        batched = (ctypes.c_void_p * n_participants)()
        for i in range(n_participants):
            functions = [lane[i].stepper_functions() for lane in lanes]
            if len({f[1:] for f in functions}) != 1:
                raise ValueError(f"{names[i]}: its lanes' instances are not of one library (the stepper calls the "
                                 "same functions for every lane)")
            for lane, f in enumerate(functions):
                components[i * n_lanes + lane] = f[0]
            offered = {getattr(lane[i], "stepper_lanes", lambda: None)() for lane in lanes}
            batched[i] = offered.pop() if len(offered) == 1 else None
        metas = [self._metadata(lane, t_start, t_end) for lane in lanes]
        kept = [_Columns(len(keep)) for _ in lanes]
        rows = np.full((n_lanes, min(64, n_steps) + 1, n_columns), np.nan)
        for lane_index, lane in enumerate(lanes):
            self._check_clocks(lane, t_start)
            rows[lane_index, 0] = self._first_row(lane, t_start)
        if read is not None:
            rows[:, 0, [j for j in range(n_columns) if j not in read]] = np.nan
        wall0 = time.perf_counter()
        ended, written = self._lanes_loop(lanes, n_steps, t0_ns, h_ns, rows, keep, kept, stepped, components,
                                          batched, largest, gauss_seidel, progress)
        out = []
        for lane in range(n_lanes):
            times, data = kept[lane].arrays()
            meta = dict(metas[lane], wall_time=time.perf_counter() - wall0,
                        completed_steps=max(int(written[lane]) - 1, 0))
            recording = Recording(times, [self.signals[j] for j in keep], data, meta)
            if lane in ended:
                ended[lane].recording = recording
                out.append(ended[lane])
            else:
                out.append(recording)
        return out

    def _lanes_loop(self, lanes, n_steps, t0_ns, h_ns, rows, keep, kept, stepped, components, batched, largest,
                    gauss_seidel, progress) -> tuple:
        """:meth:`run_lanes`'s stepping, chunk by chunk with the compiled stepper, each lane's final rows handed to
        its ``kept``: (the error of each lane that failed, by lane; the rows written of each lane)."""
        n_lanes, n_columns, n_participants = len(lanes), rows.shape[2], len(self.participants)
        buffer = np.zeros(largest)
        alive = np.ones(n_lanes, dtype=np.int64)
        done = np.zeros(n_lanes, dtype=np.int64)
        failures = (compiled.Failure * n_lanes)()
        ended: dict = {}  # lane -> its error
        written = np.zeros(n_lanes, dtype=np.int64)
        stepper = compiled.run_lanes_function()

        def hand_over(lane, block, k0):
            times = (t0_ns + h_ns * np.arange(k0, k0 + len(block), dtype=np.int64)) / 1e9
            kept[lane].append(times, block[:, keep])
            written[lane] = k0 + len(block)

        k, chunk = 0, min(64, MAX_CHUNK)
        interrupt = _InterruptFlag()
        with interrupt:
            while k < n_steps and alive.any():
                m = min(chunk, n_steps - k)
                if rows.shape[1] < m + 1:
                    carry = rows[:, 0].copy()
                    rows = np.full((n_lanes, m + 1, n_columns), np.nan)
                    rows[:, 0] = carry
                wall = time.perf_counter()
                stepper(ctypes.addressof(stepped), n_participants, ctypes.addressof(components),
                        ctypes.addressof(batched), n_lanes, int(gauss_seidel), t0_ns, h_ns, k, k + m,
                        rows.ctypes.data, rows.shape[1], n_columns, buffer.ctypes.data, alive.ctypes.data,
                        ctypes.addressof(failures), done.ctypes.data)
                wall = time.perf_counter() - wall
                for lane in range(n_lanes):
                    if lane in ended:
                        continue
                    finished = int(done[lane])
                    if finished:
                        hand_over(lane, rows[lane, :finished], k)
                    if not alive[lane]:  # it failed in this chunk: its last row reached is its last
                        hand_over(lane, rows[lane, finished:finished + 1], k + finished)
                        f = failures[lane]
                        s = lanes[lane][f.participant]
                        calls = CALLS_OF[getattr(s, "stepper_abi", ABI_FMI2)]
                        ended[lane] = _error_of(s, f.status, calls[f.call], (t0_ns + h_ns * f.step) / 1e9)
                    else:
                        rows[lane, 0] = rows[lane, finished]
                k += m
                if progress is not None:
                    progress(k, n_steps)
                if interrupt.raised:
                    raise KeyboardInterrupt
                chunk = _next_chunk(chunk, wall, MAX_CHUNK)
        for lane in range(n_lanes):
            if lane not in ended:
                hand_over(lane, rows[lane, :1], n_steps)  # the row of the last communication point
        return ended, written

    def _metadata(self, participants, t_start: float, t_end: float) -> dict:
        """What a recording of a run of ``participants`` says of it."""
        return {"step_size": self.step_size, "t_start": t_start, "t_end": t_end, "scheme": self.scheme,
                "order": [s.name for s in participants], "connections": [list(c) for c in self.connections],
                "unconnected_inputs": self.unconnected, "fmus": {s.name: s.describe() for s in participants}}

    def _check_clocks(self, participants, t_start: float) -> None:
        """Refuse a participant whose periodic clock does not tick at the step (the master ticks it once a step)."""
        for s in participants:
            interval = getattr(s, "clock_interval", None)
            if interval is not None and abs(interval - self.step_size) > 1e-9 * interval:
                raise CoSimulationError(s.name, t_start, f"its clock ticks every {interval:g} s; the master, which "
                                                         f"ticks it once per step, steps {self.step_size:g} s")

    def _first_row(self, participants, t_start: float) -> np.ndarray:
        """The row of the start point: every output of ``participants``, in the connections' units."""
        row0 = np.zeros(len(self.signals))
        for s in participants:
            outputs = self._outputs[s.name]
            row0[self._first_column[s.name]:self._first_column[s.name] + len(outputs)] = \
                np.asarray(_get_outputs(s, outputs, t_start)) * [getattr(p, "scale", 1.0) for p in outputs]
        return row0

    def _named(self, name: str) -> list[int]:
        """The columns of the signals ``name`` names, as "name" or "FMU.name"."""
        return [j for j, s in enumerate(self.signals) if name in (s.name, f"{s.fmu}.{s.name}")]

    def _kept_columns(self, record) -> list[int]:
        if record is None:
            return list(range(len(self.signals)))
        out = []
        for name in record:
            matches = self._named(name)
            if len(matches) != 1:
                raise KeyError(f"{name!r} names {len(matches)} signals of the co-simulation")
            out.append(matches[0])
        return out

    def _read_columns(self, keep, sinks) -> set | None:
        """The columns each step must read: those kept, those connected to an input, and those the sinks read
        (a sink's ``reads``, signal names); None (every column) where a sink does not say what it reads.

        Returns
        -------
        set of int or None
        """
        read = set(keep)
        for _, source_columns, _ in self._wiring.values():
            read.update(source_columns)
        for sink in sinks:
            names = getattr(sink, "reads", None)
            if names is None:
                return None
            read.update(j for name in names for j in self._named(name))
        return None if len(read) == len(self.signals) else read

    def _stepped(self, read, gauss_seidel: bool, participants=None) -> tuple:
        """The compiled stepper's table of the participants (``participants``, in this co-simulation's order:
        its own by default): (the table, the ctypes arrays it points into, the buffer's size)."""
        participants = self.participants if participants is None else participants
        stepped = (_Participant * len(participants))()
        arrays = []  # keep the ctypes arrays alive while the stepper reads them
        largest = max([len(v[0]) for v in self._wiring.values()] + [1])
        for j, s in enumerate(participants):
            component, set_real, get_real, do_step = s.stepper_functions()
            in_vr, in_col, in_scale = self._wiring[s.name]
            first = self._first_column[s.name]
            outputs = [(first + k, p) for k, p in enumerate(self._outputs[s.name]) if read is None or first + k in read]
            discrete = [column for column, p in outputs if p.discrete] if gauss_seidel else []
            every = len(outputs) == len(self._outputs[s.name])
            a = ((ctypes.c_uint * max(len(in_vr), 1))(*in_vr), (ctypes.c_int64 * max(len(in_col), 1))(*in_col),
                 (ctypes.c_uint * max(len(outputs), 1))(*[p.value_reference for _, p in outputs]),
                 (ctypes.c_int64 * max(len(discrete), 1))(*discrete),
                 (ctypes.c_int64 * max(len(outputs), 1))(*[column for column, _ in outputs]),
                 (ctypes.c_double * max(len(in_scale), 1))(*in_scale),
                 (ctypes.c_double * max(len(outputs), 1))(*[getattr(p, "scale", 1.0) for _, p in outputs]))
            arrays.append(a)
            scaled_in = any(x != 1.0 for x in in_scale)
            scaled_out = any(getattr(p, "scale", 1.0) != 1.0 for _, p in outputs)
            largest = max(largest, 0 if every else len(outputs))
            stepped[j] = _Participant(component, set_real, get_real, do_step, len(in_vr),
                                      ctypes.addressof(a[0]), ctypes.addressof(a[1]), len(outputs),
                                      ctypes.addressof(a[2]), first, len(discrete), ctypes.addressof(a[3]),
                                      getattr(s, "stepper_abi", ABI_FMI2), getattr(s, "stepper_clock", 0),
                                      None if every else ctypes.addressof(a[4]),
                                      ctypes.addressof(a[5]) if scaled_in else None,
                                      ctypes.addressof(a[6]) if scaled_out else None)
        return stepped, arrays, largest

    def _loop(self, n_steps, t0_ns, h_ns, row0, keep, kept, sinks, progress, interrupt) -> None:
        """Step in chunks with the compiled stepper, handing the final rows to ``kept`` and the sinks.

        The row of t_k is final once step k has run (in Gauss-Seidel that step writes the commands it
        computes into it), so after each chunk the last row waits for the next chunk; it is handed over
        when the run ends, fails or is interrupted.
        """
        n_columns = len(self.signals)
        gauss_seidel = self.scheme == "gauss-seidel"
        read = self._read_columns(keep, sinks)
        stepped, arrays, largest = self._stepped(read, gauss_seidel)
        buffer = np.zeros(largest)
        failure, completed = compiled.Failure(), ctypes.c_int64()
        stepper = compiled.run_function()

        def hand_over(block, k0):
            times = (t0_ns + h_ns * np.arange(k0, k0 + len(block), dtype=np.int64)) / 1e9
            kept.append(times, block[:, keep])
            for sink in sinks:
                if sink.write(times, block) is True:
                    self._stopped = type(sink).__name__
            self._written = k0 + len(block)

        largest_chunk = min([MAX_CHUNK] + [int(getattr(sink, "max_chunk", MAX_CHUNK)) for sink in sinks])
        chunk = min(64, largest_chunk)
        k = 0
        rows = np.full((chunk + 1, n_columns), np.nan)  # a column no step reads stays NaN
        rows[0] = row0
        if read is not None:
            rows[0, [j for j in range(n_columns) if j not in read]] = np.nan
        try:
            while k < n_steps:
                m = min(chunk, n_steps - k)
                if rows.shape[0] < m + 1:
                    carry = rows[0].copy()
                    rows = np.full((m + 1, n_columns), np.nan)
                    rows[0] = carry
                wall = time.perf_counter()
                status = stepper(ctypes.addressof(stepped), len(self.participants), int(gauss_seidel), t0_ns, h_ns,
                                 k, k + m, rows.ctypes.data, n_columns, buffer.ctypes.data, ctypes.byref(failure),
                                 ctypes.byref(completed))
                wall = time.perf_counter() - wall
                finished = completed.value
                if finished:
                    hand_over(rows[:finished], k)
                    k += finished
                    rows[0] = rows[finished]
                if status:
                    s = self.participants[failure.participant]
                    calls = CALLS_OF[getattr(s, "stepper_abi", ABI_FMI2)]
                    raise _error_of(s, failure.status, calls[failure.call], (t0_ns + h_ns * failure.step) / 1e9)
                if progress is not None:
                    progress(k, n_steps)
                if interrupt.raised:
                    raise KeyboardInterrupt
                if self._stopped:
                    break
                chunk = _next_chunk(chunk, wall, largest_chunk)
        finally:
            hand_over(rows[:1], k)  # the row of the last communication point reached


class _Columns:
    """The kept columns of a run, chunk by chunk."""

    def __init__(self, width: int):
        self.width = width
        self.times, self.blocks = [], []

    def append(self, times, block) -> None:
        if self.width == 0:  # nothing kept, not even the times: memory flat in the run's length
            return
        self.times.append(times)
        self.blocks.append(np.array(block))

    def arrays(self):
        if not self.blocks:
            return np.zeros(0), np.zeros((0, self.width))
        return np.concatenate(self.times), np.concatenate(self.blocks)


#: The signals that end a run the way Ctrl-C does: the rows kept, the sidecar saying it is incomplete.
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class _InterruptFlag:
    """Ctrl-C (or SIGTERM, SIGHUP) during a run sets a flag that the master reads between chunks (main thread only).

    A KeyboardInterrupt raised inside an FMU's own Python code (pythonfmu) would end that FMU with
    fmi2Fatal; the flag lets the run stop between chunks, with every FMU intact.
    """

    def __init__(self):
        self.raised = False
        self.signal = None
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for number in STOP_SIGNALS:
                try:
                    self._previous[number] = signal.signal(number, self._handler)
                except (ValueError, OSError):
                    pass
        return self

    def _handler(self, signum, frame):
        if self.raised:  # a second one: stop at once
            raise KeyboardInterrupt
        self.raised, self.signal = True, signum

    def __exit__(self, *exc):
        for number, previous in self._previous.items():
            signal.signal(number, previous)
        return False


def _next_chunk(chunk: int, wall: float, largest: int) -> int:
    """The steps of the next chunk, from this one's and its wall time: about CHUNK_SECONDS, at most ``largest``."""
    return int(min(largest, max(16, chunk * min(4.0, CHUNK_SECONDS / max(wall, 1e-6)))))


def _start(participant, t_start: float, t_end: float) -> None:
    try:
        participant.start(t_start, t_end)
    except CoSimulationError:
        raise
    except Exception as err:  # a core instance raises its own error type: the same report
        raise CoSimulationError(participant.name, t_start, str(getattr(err, "message", err)),
                                status=getattr(err, "status", 3)) from None


def _get_outputs(participant, outputs, t: float) -> list[float]:
    try:
        return participant.get_real([p.value_reference for p in outputs])
    except CoSimulationError:
        raise
    except Exception as err:
        raise CoSimulationError(participant.name, t, str(getattr(err, "message", err))) from None


def _error_of(participant: Participant, status: int, call: str, t: float) -> CoSimulationError:
    participant.note_status(status)
    message = participant.last_error(f"{call} returned fmi2{STATUS[status]}")
    return CoSimulationError(participant.name, t, message, status=status)


def _close(sinks, metadata, error) -> None:
    for sink in sinks:
        sink.close(metadata, error)
