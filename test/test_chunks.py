"""tpp_ros.chunks: grid nodes cut into nearly equal chunks."""

import numpy as np
import pytest

from tpp_ros import chunks


@pytest.mark.parametrize('count, largest', [(0, 4), (1, 4), (4, 4), (5, 4), (10001, 6144),
                                            (10001, 16384), (8192, 4096)])
def test_even_slices_cover_the_range_in_nearly_equal_chunks(count, largest):
    parts = chunks.even_slices(count, largest)
    covered = np.concatenate([np.arange(count)[part] for part in parts])
    assert np.array_equal(covered, np.arange(count))
    lengths = [part.stop - part.start for part in parts]
    assert max(lengths) <= largest
    assert max(lengths) - min(lengths) <= 1
    assert len(parts) == max(-(-count // largest), 1)
