"""Keep the memory numpy frees inside the process, for the next temporaries of a plan.

A plan allocates and frees thousands of numpy temporaries of tens of kB to a few MB. By
default glibc hands the top of its heap back to the kernel as soon as more than 128 kB-2 MB
of it is free (``M_TRIM_THRESHOLD``), and serves blocks above 128 kB-32 MB by a fresh
``mmap`` (``M_MMAP_THRESHOLD``); the next temporary then faults its pages in again, zeroed
by the kernel. glibc raises both thresholds by itself after large blocks are freed, so a loop
of identical plans mostly escapes this, but a process that plans different grids (a node
serving requests) does not. The paper's example, alternating N = 1000, 10000, 100, the plan at
N = 10000 took 31-36 ms, 20 ms with the thresholds raised (the reduced dynamics alone, timed
in a loop: 1.06 -> 0.41 ms at N = 1000).

:func:`keep_freed_memory` raises both thresholds for the whole process (``mallopt``). The
price is that up to TRIM_THRESHOLD of freed memory stays with the process after a large plan.
Elsewhere than glibc it does nothing.
"""

from __future__ import annotations

import ctypes
import os

#: mallopt parameter numbers (glibc's malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: Free memory at the heap's top kept before it is given back to the kernel, bytes.
TRIM_THRESHOLD = 64 * 2 ** 20
#: Blocks from this size on are mapped on their own (glibc's largest dynamic value), bytes.
MMAP_THRESHOLD = 32 * 2 ** 20


def keep_freed_memory() -> bool:
    """Raise glibc's trim and mmap thresholds; return whether it did (False if not glibc)."""
    try:
        glibc = os.confstr('CS_GNU_LIBC_VERSION')    # only glibc answers this name
        mallopt = ctypes.CDLL(None).mallopt
    except (ValueError, OSError, AttributeError):    # no confstr, no such name, no mallopt
        return False
    if not glibc:
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    return bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
                and mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD))
