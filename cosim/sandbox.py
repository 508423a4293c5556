"""A process of its own for code the master does not trust: an FMU from another tool.

An FMU's binary runs in the process that loads it, so a segmentation fault in it ends that process, and a
``doStep`` that never returns holds it for ever.  A :class:`Sandbox` is a child process (``python -m
cosim.sandbox``) that runs calls for its parent, one at a time, each within a time limit:

* the call is a module-level function and plain arguments, pickled over a pipe; so is its result;
* the child lives on between calls, so what it holds (an FMU instantiated once and reset between runs) is
  reused: a call costs a pipe's round trip, not a process's start;
* a child that dies mid-call (a signal) raises :class:`Crashed` naming the signal; one that overruns the call's
  time limit is killed and raises :class:`TimedOut`; either way the next call starts a new child, and the parent
  and everything it holds are untouched;
* the child dies with its parent (Linux's parent-death signal, and the end of its input);
* Ctrl-C reaches the child as it reaches the parent (one process group); the parent waits a moment for the
  child's answer (a run that stops between chunks with its rows kept) before it gives up on it.

The child's own standard output is its standard error: whatever the FMU prints cannot garble the pipe.
"""
from __future__ import annotations

import importlib
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import time

#: How long the parent waits for a child's answer after Ctrl-C (the run stops between chunks, 0.2 s apart).
INTERRUPT_GRACE = 10.0
#: How long a child may take to start (import this module and answer), on a loaded machine.
START_TIMEOUT = 120.0


class SandboxError(RuntimeError):
    """A call that did not return: the child crashed or overran its time limit, or the call raised."""


class Crashed(SandboxError):
    """The child died during the call; ``signal`` is what killed it (None for an exit)."""

    def __init__(self, message: str, signal_number: int | None):
        super().__init__(message)
        self.signal = signal_number


class TimedOut(SandboxError):
    """The call overran its time limit; the child was killed."""

    def __init__(self, message: str, limit: float):
        super().__init__(message)
        self.limit = limit


class Raised(SandboxError):
    """The call raised an exception in the child (``kind`` its type's name)."""

    def __init__(self, message: str, kind: str):
        super().__init__(message)
        self.kind = kind


def signal_name(number: int) -> str:
    """``SIGSEGV (segmentation fault)`` for 11, and so on.

    Returns
    -------
    str
    """
    try:
        name = signal.Signals(number).name
    except ValueError:
        return f"signal {number}"
    what = {"SIGSEGV": "segmentation fault", "SIGBUS": "bus error", "SIGFPE": "arithmetic exception",
            "SIGILL": "illegal instruction", "SIGABRT": "abort", "SIGKILL": "killed"}.get(name)
    return f"{name} ({what})" if what else name


class Sandbox:
    """A child process that runs :meth:`call` for this one (see the module).

    Parameters
    ----------
    environment : dict, optional
        Variables added to the child's environment.
    preload : sequence of str
        Modules the child imports before it says it is ready, so that no call's time limit pays for them.
    """

    def __init__(self, environment: dict | None = None, preload=()):
        self._environment = dict(environment or {})
        self._preload = tuple(preload)
        self._child: subprocess.Popen | None = None

    @property
    def pid(self) -> int | None:
        """The child's process id (None before the first call or after a crash).

        Returns
        -------
        int or None
        """
        return self._child.pid if self._child is not None else None

    def _start(self) -> subprocess.Popen:
        env = dict(os.environ, **self._environment)
        # the child finds this package where the parent does, installed or not
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        child = subprocess.Popen([sys.executable, "-m", "cosim.sandbox", str(os.getpid()), *self._preload],
                                 stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, env=env, close_fds=True)
        self._child = child
        _widen(child.stdout.fileno())
        _widen(child.stdin.fileno())
        try:
            kind, _ = self._receive(time.monotonic() + START_TIMEOUT, START_TIMEOUT)
        except SandboxError:
            self._stop()
            raise
        if kind != "ready":
            self._stop()
            raise SandboxError(f"the sandbox did not start ({kind})")
        return child

    def call(self, function, *args, timeout: float | None = None):
        """``function(*args)`` in the child, within ``timeout`` seconds (None: no limit).

        Returns
        -------
        object
            What the function returned.

        Raises
        ------
        Crashed, TimedOut
            The child died, or overran; it is gone, the next call starts another.
        Raised
            The function raised (the child lives on).
        KeyboardInterrupt
            Ctrl-C, once the child has answered (or given up on).
        """
        child = self._child if self._child is not None and self._child.poll() is None else self._start()
        payload = pickle.dumps((function.__module__, function.__qualname__, args), protocol=pickle.HIGHEST_PROTOCOL)
        try:
            child.stdin.write(struct.pack("<Q", len(payload)) + payload)
            child.stdin.flush()
        except (BrokenPipeError, OSError):
            raise self._crashed("before the call") from None
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            kind, value = self._receive(deadline, timeout)
        except KeyboardInterrupt:
            # the child had the same Ctrl-C (one process group) or gets it now, and stops between chunks
            try:
                child.send_signal(signal.SIGINT)
                kind, value = self._receive(time.monotonic() + INTERRUPT_GRACE, INTERRUPT_GRACE)
            except (SandboxError, OSError, KeyboardInterrupt):
                self._stop()
                raise KeyboardInterrupt from None
            if kind == "interrupted":
                raise KeyboardInterrupt from None
        if kind == "ok":
            return value
        if kind == "interrupted":
            raise KeyboardInterrupt
        raise Raised(value[1], value[0])

    def _receive(self, deadline: float | None, limit: float | None):
        (count,) = struct.unpack("<Q", self._read(8, deadline, limit))
        sizes = struct.unpack(f"<{count}Q", self._read(8 * count, deadline, limit))
        main, *buffers = (self._read(size, deadline, limit) for size in sizes)
        return pickle.loads(main, buffers=buffers)

    def _read(self, n: int, deadline: float | None, limit: float | None) -> bytearray:
        child = self._child
        fd = child.stdout.fileno()
        buffer = bytearray(n)  # read in place: a run's recorded signals are a megabyte
        view, got = memoryview(buffer), 0
        while got < n:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                self._stop()
                raise TimedOut(f"no answer within {limit:g} s; its process was killed", limit)
            count = os.readv(fd, [view[got:]])
            if not count:
                raise self._crashed("during the call")
            got += count
        return buffer

    def _crashed(self, when: str) -> Crashed:
        child = self._child
        try:
            code = child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._stop()
            code = None
        self._child = None
        if code is not None and code < 0:
            return Crashed(f"its process died of {signal_name(-code)} {when}", -code)
        return Crashed(f"its process ended {when} (exit status {code})", None)

    def _stop(self) -> None:
        child, self._child = self._child, None
        if child is None:
            return
        try:
            child.kill()
        except OSError:
            pass
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        for stream in (child.stdin, child.stdout):
            try:
                stream.close()
            except OSError:
                pass

    def close(self) -> None:
        """End the child (it ends by itself with its input too)."""
        child = self._child
        if child is not None and child.poll() is None:
            try:
                child.stdin.close()
                child.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self._stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            self._stop()
        except Exception:  # noqa: BLE001 (at interpreter exit)
            pass


#: Linux's fcntl command that sets a pipe's buffer (F_SETPIPE_SZ), and the size asked for: a run's recorded
#: signals (about 1 MB for 20 s) pass in one write instead of sixteen 64 kB turns (4 ms a run -> about 1 ms).
F_SETPIPE_SZ = 1031
PIPE_SIZE = 1 << 20


def _widen(fd: int) -> None:
    """Ask for a larger pipe buffer where the system allows it (Linux, up to its pipe-max-size)."""
    if not sys.platform.startswith("linux"):
        return
    import fcntl
    for size in (PIPE_SIZE, PIPE_SIZE // 4):
        try:
            fcntl.fcntl(fd, F_SETPIPE_SZ, size)
            return
        except OSError:
            continue


def _serve(parent: int, preload=()) -> None:
    """The child's loop: import ``preload``, read a call, run it, answer; end at the end of the input."""
    if sys.platform.startswith("linux"):
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: die with the parent
        if os.getppid() != parent:
            os._exit(1)
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # what the FMU prints goes to standard error, never into the answers
    sys.stdout = sys.stderr
    calls = sys.stdin.buffer

    def answer(kind, value) -> None:
        # protocol 5 with out-of-band buffers: a recording's arrays are written from where they lie, not copied
        # into the pickle first (a run's signals are a megabyte)
        buffers = []
        try:
            payload = pickle.dumps((kind, value), protocol=5, buffer_callback=buffers.append)
        except Exception as err:  # noqa: BLE001 (an unpicklable result: say so)
            buffers = []
            payload = pickle.dumps(("raised", (type(err).__name__, f"its result cannot be sent back ({err})")))
        raw = [payload, *(b.raw() for b in buffers)]
        answers.write(struct.pack(f"<Q{len(raw)}Q", len(raw), *(r.nbytes if isinstance(r, memoryview) else len(r)
                                                                  for r in raw)))
        for part in raw:
            answers.write(part)
        answers.flush()

    for module in preload:
        importlib.import_module(module)
    answer("ready", None)
    while True:
        head = calls.read(8)
        if len(head) < 8:
            return
        (size,) = struct.unpack("<Q", head)
        module, name, args = pickle.loads(calls.read(size))
        try:
            function = importlib.import_module(module)
            for part in name.split("."):
                function = getattr(function, part)
            answer("ok", function(*args))
        except KeyboardInterrupt:
            answer("interrupted", None)
        except Exception as err:  # noqa: BLE001 (the parent raises it as Raised)
            answer("raised", (type(err).__name__, str(err)))


if __name__ == "__main__":
    _serve(int(sys.argv[1]) if len(sys.argv) > 1 else os.getppid(), sys.argv[2:])
