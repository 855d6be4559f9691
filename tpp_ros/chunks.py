"""Grid nodes in chunks: the pointwise passes work a few thousand nodes at a time.

A pass over all nodes at once makes temporaries that leave a core's cache on long grids;
cut into chunks it stays near the CPU, the same numbers (every node is computed on its own).
"""

from __future__ import annotations


def even_slices(count: int, largest: int) -> list:
    """Slices of nearly equal lengths, at most ``largest``, covering range(count) in order.

    Cut at ``largest`` the last chunk may be a short one, which pays a whole pass's fixed
    cost for a few nodes; equal chunks share it. ``count`` 0 gives one empty slice.
    """
    if count <= largest:
        return [slice(0, count)]
    pieces = -(-count // largest)
    bounds = [count * k // pieces for k in range(pieces + 1)]
    return [slice(start, stop) for start, stop in zip(bounds[:-1], bounds[1:])]
