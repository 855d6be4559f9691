"""tpp_ros.allocator: the pages a plan frees stay with the process for the next one."""

from __future__ import annotations

import platform
import resource

import numpy as np
import pytest

from tpp_ros import allocator

GLIBC = platform.libc_ver()[0] == 'glibc'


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
            del a, b


@pytest.mark.skipif(not GLIBC, reason='M_TOP_PAD is a glibc malloc setting')
def test_freed_temporaries_are_reused_without_page_faults():
    assert allocator.keep_freed_memory()
    _temporaries()                               # the heap grows to hold them once
    assert _faults_of(_temporaries) < 50         # then they reuse its pages (was ~5000)


def test_elsewhere_it_says_it_cannot(monkeypatch):
    monkeypatch.setattr(allocator.sys, 'platform', 'darwin')
    assert allocator.keep_freed_memory() is False
