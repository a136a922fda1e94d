import os
import sys
import time

import pytest

# Shared test builders live in tests/helpers.py.
sys.path.insert(0, os.path.dirname(__file__))

# FRAGDEM_COMPILE_LOG=FOLDER: each test process writes there what numba compiled (not what it
# loaded from its cache), with the seconds and the test that asked for it, one line per
# compile: function, seconds without its callees' compiles, seconds in all, depth, test.
# `python benchmarks/compile_time.py --log FOLDER` sums them up.
COMPILE_LOG = os.environ.get("FRAGDEM_COMPILE_LOG")
_current_test = ["(collection)"]

if COMPILE_LOG:
    from numba.core import event

    class _CompileLog(event.Listener):
        def __init__(self):
            self.open = []      # [start, seconds of callees] of the compiles under way
            self.lines = []

        def on_start(self, event_):
            self.open.append([time.perf_counter(), 0.0])

        def on_end(self, event_):
            start, callees = self.open.pop()
            seconds = time.perf_counter() - start
            if self.open:
                self.open[-1][1] += seconds
            dispatcher = event_.data["dispatcher"]
            name = f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}"
            self.lines.append(f"{name}\t{seconds - callees:.3f}\t{seconds:.3f}\t"
                              f"{len(self.open)}\t{_current_test[0]}")

    _LISTENER = _CompileLog()
    event.register("numba:compile", _LISTENER)

    @pytest.hookimpl(wrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        _current_test[0] = item.nodeid
        return (yield)

    def pytest_sessionfinish(session):
        os.makedirs(COMPILE_LOG, exist_ok=True)
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        with open(os.path.join(COMPILE_LOG, f"compiles-{worker}-{os.getpid()}.tsv"), "w") as log:
            log.write("\n".join(_LISTENER.lines) + "\n")
