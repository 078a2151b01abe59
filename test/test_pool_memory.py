"""The soil pool's memory: zeroed, writable, lazily faulted, without huge pages (issue 13 §2)."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.pool_memory import lazy_zeros


def _hugepage_advised(array: np.ndarray) -> bool | None:
    """Return whether the mapping holding ``array`` has THP advice (smaps ``hg``), or None."""
    # The middle: numpy advises from the first page boundary on, a mapping of its own.
    start = array.__array_interface__['data'][0] + array.nbytes // 2
    try:
        with open('/proc/self/smaps') as smaps:
            lines = smaps.read().splitlines()
    except OSError:
        return None
    inside = False
    for line in lines:
        head = line.split()[0]
        if '-' in head and not head.endswith(':'):
            low, high = (int(v, 16) for v in head.split('-'))
            inside = low <= start < high
        elif inside and head == 'VmFlags:':
            return 'hg' in line.split()[1:]
    return None


def _thp_mode() -> str:
    """Return the kernel's transparent huge page mode ('' if unknown)."""
    try:
        with open('/sys/kernel/mm/transparent_hugepage/enabled') as mode:
            text = mode.read()
    except OSError:
        return ''
    return text.split('[')[1].split(']')[0] if '[' in text else ''


def _numpy_advises() -> bool:
    """Return whether numpy advises huge pages (off with NUMPY_MADVISE_HUGEPAGE=0)."""
    try:
        from numpy._core.multiarray import _get_madvise_hugepage
    except ImportError:
        return False
    return bool(_get_madvise_hugepage())


def test_lazy_zeros_is_a_zeroed_writable_array_of_the_shape_and_type():
    a = lazy_zeros((3, 5, 4))
    assert a.shape == (3, 5, 4) and a.dtype == np.float64 and a.flags.c_contiguous
    assert a.flags.writeable and not a.any()
    a[1, 2, 3] = 7.5
    assert a.sum() == 7.5
    codes = lazy_zeros((2, 8), np.uint16)
    assert codes.dtype == np.uint16 and not codes.any()
    assert lazy_zeros((0, 4)).shape == (0, 4)


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='reads /proc/self/smaps')
def test_the_pool_is_mapped_without_huge_page_advice_where_numpy_would_advise_it():
    plain = np.zeros((64, 1 << 16))  # 32 MiB: numpy advises MADV_HUGEPAGE where it can
    plain[0, 0] = 1.0
    pool = lazy_zeros((64, 1 << 16))
    pool[0, 0] = 1.0
    assert _hugepage_advised(pool) is False
    grid = TerrainModel({'grid.resolution_m': 0.05}).grid
    grid.state[0, 0, 0] = 1.0
    assert _hugepage_advised(grid.state) is False
    if _thp_mode() in ('always', 'madvise') and _numpy_advises():
        assert _hugepage_advised(plain) is True  # the check sees the advice numpy gives


def test_a_grid_pool_survives_growth_with_its_values():
    model = TerrainModel({'grid.resolution_m': 0.1, 'grid.resident_radius_m': 0.0})
    grid = model.grid
    capacity = grid.state.shape[0]
    for k in range(capacity + 1):
        grid.tile_slot(k, 0)
    assert grid.state.shape[0] == 2 * capacity
    assert np.all(grid.density[: capacity + 1] == grid.initial_density_kg_m3)
    assert not grid.state[capacity + 1:].any()
