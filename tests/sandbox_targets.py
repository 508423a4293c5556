"""Functions the sandbox's tests call in its child process (a module the child imports by name)."""
import ctypes
import os
import time


def pid() -> int:
    return os.getpid()


def echo(value):
    return value


def fail(text: str):
    raise ValueError(text)


def segfault():
    ctypes.string_at(0)  # reads address 0: SIGSEGV


def hang():
    while True:
        time.sleep(0.05)


def shout(text: str) -> str:
    print(text)  # the child's standard output goes to its standard error, not into the answers
    return text
