"""tpp_ros.heap: glibc keeps freed memory in the process (the planner's temporaries reuse it)."""

import os
import resource

import numpy as np
import pytest

from tpp_ros import heap


def _glibc():
    try:
        return bool(os.confstr('CS_GNU_LIBC_VERSION'))
    except (AttributeError, ValueError, OSError):
        return False


def test_keep_freed_memory_says_whether_it_applied():
    assert heap.keep_freed_memory() is _glibc()
    assert heap.keep_freed_memory() is _glibc()          # idempotent


def _faults_of(work) -> int:
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    work()
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


def _temporaries():
    """Arrays of 0.5-4 MB made, used and freed in turn, as a plan's stages do."""
    for _ in range(20):
        for size in (1 << 16, 1 << 18, 1 << 19):
            a = np.ones(size)
            b = a * 2.0
            assert b[-1] == 2.0
            del a, b


@pytest.mark.skipif(not _glibc(), reason='glibc only')
def test_freed_temporaries_are_reused_without_page_faults():
    assert heap.keep_freed_memory()
    _temporaries()                               # the heap grows to hold them once
    assert _faults_of(_temporaries) < 50         # then they reuse its pages (~5000 without)


def test_without_glibc_it_does_nothing(monkeypatch):
    monkeypatch.setattr(heap.os, 'confstr', lambda name: None)
    assert heap.keep_freed_memory() is False
