"""Keep the memory a plan frees for the next one (glibc's malloc), instead of returning it.

A plan allocates and frees numpy temporaries of 0.1-10 MB hundreds of times (arrays over a
few thousand nodes). By default glibc's malloc gives the free top of its heap back to the
kernel (trimming) as soon as it exceeds a threshold, so the next arrays land on fresh pages
that the kernel must map and zero on first touch: measured on this project's machine, about
2000 page faults and 4-8 ms of system time per UR5e plan at N = 1000 (20-30 % of the plan),
400 faults per paper plan at N = 1000 and 4000 (9 ms) at N = 10000. Asking malloc to keep
:data:`TOP_PAD` bytes at the top of the heap when it trims (glibc's ``M_TOP_PAD``) removes
them: the pages stay mapped and are reused. It costs no memory the process has not already
used (the pad is only ever pages it had touched), at most TOP_PAD of it kept after a plan.

Only glibc has this setting; elsewhere (macOS, musl, Windows) :func:`keep_freed_memory`
does nothing and says so.
"""

from __future__ import annotations

import ctypes
import sys

#: glibc's mallopt parameter number of M_TOP_PAD (malloc.h).
M_TOP_PAD = -2
#: Bytes kept at the top of the heap: the temporaries of a plan on 10000 nodes fit.
TOP_PAD = 64 * 1024 * 1024


def keep_freed_memory(pad: int = TOP_PAD) -> bool:
    """Ask glibc's malloc to keep ``pad`` bytes at its heap top; False where it cannot.

    Process-wide, and safe to call again (the last value holds).
    """
    if not sys.platform.startswith('linux'):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return mallopt(M_TOP_PAD, int(pad)) == 1
