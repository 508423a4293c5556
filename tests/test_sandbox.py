"""The sandbox (cosim/sandbox.py): calls in a child process that lives across calls, whose crash or hang costs only
the call it was running."""
import signal
from pathlib import Path

import numpy as np
import pytest

import sandbox_targets as targets
from cosim.sandbox import Crashed, Raised, Sandbox, TimedOut

HERE = Path(__file__).resolve().parent


@pytest.fixture
def box():
    with Sandbox(environment={"PYTHONPATH": str(HERE)}) as sandbox:
        yield sandbox


def test_calls_run_in_one_child_that_lives_across_them(box):
    first = box.call(targets.pid)
    assert first != __import__("os").getpid() and box.call(targets.pid) == first
    data = {"a": np.arange(200_000, dtype=float), "b": [1, "two"]}  # a megabyte and more, out of band
    back = box.call(targets.echo, data)
    assert np.array_equal(back["a"], data["a"]) and back["b"] == [1, "two"]
    assert box.call(targets.shout, "printed") == "printed"


def test_an_exception_is_raised_here_and_the_child_goes_on(box):
    first = box.call(targets.pid)
    with pytest.raises(Raised, match="no good") as caught:
        box.call(targets.fail, "no good")
    assert caught.value.kind == "ValueError" and box.call(targets.pid) == first


def test_a_crash_costs_the_call_and_the_next_call_gets_a_new_child(box):
    first = box.call(targets.pid)
    with pytest.raises(Crashed, match="SIGSEGV") as caught:
        box.call(targets.segfault)
    assert caught.value.signal == signal.SIGSEGV
    assert box.call(targets.pid) != first


def test_a_hang_is_cut_off_at_its_time_limit_and_its_child_killed(box):
    import os
    import time
    first = box.call(targets.pid)
    start = time.monotonic()
    with pytest.raises(TimedOut, match="no answer within 1 s"):
        box.call(targets.hang, timeout=1.0)
    assert time.monotonic() - start < 30  # a loaded machine's margin; the limit itself is 1 s
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # the killed child is gone (reaped)
        try:
            os.kill(first, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"the hung child {first} is still alive")
    assert box.call(targets.pid) != first
