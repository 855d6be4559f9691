"""tpp_ros.heap: glibc keeps freed memory in the process (the planner's temporaries reuse it)."""

import os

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


@pytest.mark.skipif(not _glibc(), reason='glibc only')
def test_memory_still_works_after_it():
    heap.keep_freed_memory()
    big = [np.ones((3, 3, 2, 10001)) for _ in range(4)]
    del big[1:]
    assert float(np.ones(5_000_000).sum()) == 5_000_000.0
    assert big[0].shape == (3, 3, 2, 10001)


def test_without_glibc_it_does_nothing(monkeypatch):
    monkeypatch.setattr(heap.os, 'confstr', lambda name: None)
    assert heap.keep_freed_memory() is False
