"""numba's threading layer: fragdem chooses it explicitly, respects the user's setting, and warns
when numba's threads were started on another layer before fragdem was imported (numba keeps the
first layer it started, whatever is chosen later)."""
import json
import os
import subprocess
import sys

import pytest


def _run(code: str, **environment) -> dict:
    env = {key: value for key, value in os.environ.items()
           if key not in ("FRAGDEM_THREADING_LAYER", "NUMBA_THREADING_LAYER")}
    env.update(environment)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=env, timeout=300, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


REPORT = """
import json, warnings
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import fragdem
import numba
numba.set_num_threads(1)
print(json.dumps({"chosen": numba.config.THREADING_LAYER, "running": numba.threading_layer(),
                  "warnings": [str(w.message) for w in caught
                               if issubclass(w.category, RuntimeWarning)]}))
"""


def test_fragdem_chooses_the_layer_when_imported_first():
    report = _run(REPORT)
    assert report["running"] == report["chosen"] != "default"
    assert report["warnings"] == []


def test_numba_setting_of_the_user_is_kept():
    report = _run(REPORT, NUMBA_THREADING_LAYER="workqueue")
    assert report["chosen"] == report["running"] == "workqueue"
    assert report["warnings"] == []


def test_threads_started_on_another_layer_before_the_import_give_a_warning():
    preferred = _run(REPORT)["chosen"]
    if preferred == "workqueue":
        pytest.skip("numba has no OpenMP layer here: fragdem's choice is the workqueue")
    started_first = "import numba\nnumba.config.THREADING_LAYER = 'workqueue'\n" \
                    "numba.set_num_threads(1)\n" + REPORT
    report = _run(started_first)
    assert report["running"] == "workqueue"
    assert len(report["warnings"]) == 1
    message = report["warnings"][0]
    assert "'workqueue'" in message and f"'{preferred}'" in message
    assert f"NUMBA_THREADING_LAYER={preferred}" in message


def test_more_threads_than_numba_can_start_run_with_a_warning():
    """A thread count above NUMBA_NUM_THREADS is not clamped silently: the simulation says so,
    and runs with the threads there are."""
    import numba

    import fragdem
    available = numba.config.NUMBA_NUM_THREADS
    try:
        with pytest.warns(RuntimeWarning, match=rf"threads = {available + 1}: .*at most "
                                                rf"{available} thread"):
            sim = fragdem.Simulation(timestep=1e-6, threads=available + 1)
        assert sim.threads == available == numba.get_num_threads()
    finally:
        numba.set_num_threads(available)
