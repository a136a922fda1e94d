"""glibc's malloc with a fixed mmap threshold, so that the large arrays freed at each neighbour
build go back to the system at once instead of staying in the heap.

glibc serves a block of at least M_MMAP_THRESHOLD bytes (128 KiB at start) with mmap and gives
it back with munmap when it is freed; but by default it raises the threshold to the size of
every such block freed, up to 32 MiB on 64-bit systems (the glibc manual, "Malloc Tunable
Parameters"; mallopt(3)). After the first neighbour build the pair arrays of a bed below some
million spheres (a few MiB each) then come from the heap, whose freed blocks stay resident,
and the holes left by one build's arrays of other sizes add to the peak memory of the next
(docs/performance.md, "Memory": 1,143 against 920 bytes per particle above the floor on the
settled bed of 100,000 spheres). Setting the threshold with mallopt also turns the raise off
(mallopt(3)), so each large array is mapped when made and unmapped when freed: the resident
memory follows the live arrays. What it costs: the pages of each large array allocated are
faulted in again when first written (zeroed by the kernel), at each neighbour build and for
the large temporaries of a step. Results do not depend on it.

``FRAGDEM_MMAP_THRESHOLD``: the threshold in bytes (default 131072, glibc's own starting
value), or ``off`` to leave glibc's dynamic threshold. Where ``MALLOC_MMAP_THRESHOLD_`` is set,
glibc has read it at start-up and fragdem sets nothing. Elsewhere than glibc (musl, macOS,
Windows) nothing is done. This is a setting of the whole process: it holds for every library
the process loads, and is made once, when ``import fragdem`` imports this module.
"""
from __future__ import annotations

import ctypes
import os
import sys

from .errors import ValidationError

VARIABLE = "FRAGDEM_MMAP_THRESHOLD"
DEFAULT_THRESHOLD = 128 * 1024
# glibc's largest mmap threshold on 64-bit systems: DEFAULT_MMAP_THRESHOLD_MAX = 4 MiB x
# sizeof(long) (malloc/malloc.c); mallopt refuses larger values
MAX_THRESHOLD = 32 * 1024 * 1024
# mallopt's parameter number of M_MMAP_THRESHOLD (malloc.h)
M_MMAP_THRESHOLD = -3

# the threshold fragdem set (bytes), or why it set none
state = {"threshold": None, "reason": "not configured yet"}


def requested_threshold(environment=os.environ) -> int | None:
    """The threshold ``FRAGDEM_MMAP_THRESHOLD`` asks for (bytes), or None for ``off``;
    refuses a value that is neither an integer in [0, MAX_THRESHOLD] nor ``off``."""
    text = environment.get(VARIABLE, "").strip()
    if not text:
        return DEFAULT_THRESHOLD
    if text.lower() == "off":
        return None
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not 0 <= value <= MAX_THRESHOLD:
        raise ValidationError(f"{VARIABLE} = {text!r} is out of range: must be an integer "
                              f"number of bytes in [0, {MAX_THRESHOLD}] (glibc's largest mmap "
                              f"threshold), or 'off'")
    return value


def _glibc():
    """The C library of this process when it is glibc, else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version   # (only glibc has it)
        libc.mallopt
    except (OSError, AttributeError):
        return None
    return libc


def configure(environment=os.environ) -> dict:
    """Fix glibc's mmap threshold as ``FRAGDEM_MMAP_THRESHOLD`` says (see the module's text);
    returns :data:`state`: the threshold set (bytes) or None, and the reason."""
    threshold = requested_threshold(environment)
    libc = _glibc()
    if threshold is None:
        state.update(threshold=None, reason=f"{VARIABLE}=off")
    elif "MALLOC_MMAP_THRESHOLD_" in environment:
        state.update(threshold=None, reason="MALLOC_MMAP_THRESHOLD_ is set (glibc's own)")
    elif libc is None:
        state.update(threshold=None, reason="not glibc")
    elif libc.mallopt(ctypes.c_int(M_MMAP_THRESHOLD), ctypes.c_int(threshold)) != 1:
        state.update(threshold=None, reason=f"mallopt refused {threshold}")
    else:
        state.update(threshold=threshold, reason="set")
    return state


configure()
