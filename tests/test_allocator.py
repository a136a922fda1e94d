"""glibc's fixed mmap threshold (fragdem.allocator): large arrays freed go back to the system.

Each case runs in a fresh interpreter: the setting is made once per process, at import."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from fragdem import allocator
from fragdem.errors import ValidationError

# In a fresh process after `import fragdem`: blocks of 3 MiB made and freed between small
# arrays that stay (they pin the heap, which then cannot shrink from its top), as the arrays of
# one neighbour build are freed among those of the state. Prints the resident memory [MiB]
# that stays after the blocks are freed.
PROBE = r"""
import json, os
import numpy as np
import fragdem
from fragdem import allocator

def resident_mib():
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

# glibc raises its dynamic threshold to the size of a mapped block when it is freed
warm = np.ones(4 * 2**20 // 8)
del warm
before = resident_mib()
blocks, pins = [], []
for _ in range(24):
    blocks.append(np.ones(3 * 2**20 // 8))
    pins.append(np.ones(10_000))   # (80 kB: from the heap under either threshold)
del blocks
print(json.dumps({"kept_mib": resident_mib() - before, "state": allocator.state}))
"""


def _probe(**environment):
    env = {key: value for key, value in os.environ.items()
           if key not in ("MALLOC_MMAP_THRESHOLD_", allocator.VARIABLE)}
    env.update(environment)
    result = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                            text=True, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


glibc_only = pytest.mark.skipif(allocator._glibc() is None, reason="the C library is not glibc")


@glibc_only
def test_freed_blocks_leave_the_resident_memory():
    fixed = _probe()
    assert fixed["state"] == {"threshold": allocator.DEFAULT_THRESHOLD, "reason": "set"}
    # 72 MiB made and freed: (almost) nothing of it stays resident
    assert fixed["kept_mib"] < 8.0
    # glibc's own dynamic threshold keeps them in the heap: the probe can tell the difference
    dynamic = _probe(**{allocator.VARIABLE: "off"})
    assert dynamic["state"]["threshold"] is None
    assert dynamic["kept_mib"] > 48.0


@glibc_only
def test_glibc_environment_variable_wins():
    state = _probe(MALLOC_MMAP_THRESHOLD_="131072")["state"]
    assert state == {"threshold": None, "reason": "MALLOC_MMAP_THRESHOLD_ is set (glibc's own)"}


@pytest.mark.parametrize("text", ["abc", "-1", str(allocator.MAX_THRESHOLD + 1), "1.5"])
def test_bad_threshold_is_refused_naming_the_variable(text):
    with pytest.raises(ValidationError, match=rf"FRAGDEM_MMAP_THRESHOLD = '{text}' is out of "
                                              r"range: .*\[0, 33554432\].*'off'"):
        allocator.requested_threshold({allocator.VARIABLE: text})


def test_threshold_settings():
    assert allocator.requested_threshold({}) == 131072
    assert allocator.requested_threshold({allocator.VARIABLE: " 65536 "}) == 65536
    assert allocator.requested_threshold({allocator.VARIABLE: "OFF"}) is None
