"""benchmarks/compile_time.py reads numba's compile events right: a function compiled with a
callee inside it gets the callee's time in its own, an interval of the LLVM lock inside another
is counted once, and the times are positive and no longer than the whole compile. (The benchmark's
fresh kernel compile takes about a minute: it is not run here.)"""
import sys
import time
from pathlib import Path

from numba import njit
from numba.core import event

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

from compile_time import compile_seconds  # noqa: E402


def test_compile_events_give_inclusive_times_and_the_llvm_share():
    @njit
    def callee(x):
        return x * x + 1.0

    @njit
    def caller(x):
        return callee(x) - callee(-x) + x

    recorder = event.RecordingListener()
    for kind in ("numba:compile", "numba:llvm_lock"):
        event.register(kind, recorder)
    try:
        start = time.time()
        caller(2.0)
        whole = time.time() - start
    finally:
        for kind in ("numba:compile", "numba:llvm_lock"):
            event.unregister(kind, recorder)
    functions, llvm = compile_seconds(recorder.buffer)
    names = {name.rsplit(".", 1)[-1]: seconds for name, seconds in functions.items()}
    assert set(names) == {"callee", "caller"}
    assert 0.0 < names["callee"] < names["caller"] <= whole
    assert 0.0 < llvm <= whole


def test_an_llvm_interval_inside_another_is_counted_once():
    lock = "numba:llvm_lock"
    start, end = event.EventStatus.START, event.EventStatus.END
    buffer = [(0.0, event.Event(lock, start)), (1.0, event.Event(lock, start)), (2.0, event.Event(lock, end)),
              (4.0, event.Event(lock, end)), (10.0, event.Event(lock, start)), (10.5, event.Event(lock, end))]
    assert compile_seconds(buffer) == ({}, 4.5)
