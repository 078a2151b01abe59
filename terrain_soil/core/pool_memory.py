"""
Zeroed arrays whose pages are faulted in one small page at a time.

The soil pool is reserved large and touched a tile at a time (:mod:`terrain_soil.core.grid`).
numpy asks the kernel for transparent huge pages on every allocation of 4 MiB or more
(``madvise(MADV_HUGEPAGE)``), and where the kernel's THP ``defrag`` setting is ``madvise``
(Debian's default) the first touch of each 2 MiB then waits for the kernel to find, compact
and zero a huge page: measured here, 6-8 ms inside a step for the first write to a fresh
tile slot (``benchmarks/long_drive.py --attribute``: one page fault in each of those steps).
:func:`lazy_zeros` maps anonymous memory itself and advises ``MADV_NOHUGEPAGE``, so a
fresh tile costs its ~30 ordinary 4 KiB faults (tens of microseconds). Where ``mmap`` or
the advice is not available it falls back to ``numpy.zeros``.
"""

from __future__ import annotations

import mmap

import numpy as np
from numpy.typing import DTypeLike, NDArray

__all__ = ['lazy_zeros']


def lazy_zeros(shape: tuple[int, ...], dtype: DTypeLike = np.float64) -> NDArray:
    """
    Return a zeroed, writable array backed by anonymous memory without huge pages.

    Parameters
    ----------
    shape : tuple of int
        Shape of the array [-].
    dtype : numpy dtype, default float64
        Element type.

    Returns
    -------
    numpy.ndarray
        C-contiguous; its pages are reserved until first written. It keeps its mapping
        alive through its ``base``.

    """
    dtype = np.dtype(dtype)
    n_bytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    advice = getattr(mmap, 'MADV_NOHUGEPAGE', None)
    if n_bytes == 0 or advice is None:
        return np.zeros(shape, dtype)
    buffer = mmap.mmap(-1, n_bytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    try:
        buffer.madvise(advice)
    except OSError:
        pass  # Advice is only advice: the memory is still zeroed and lazily faulted.
    return np.frombuffer(buffer, dtype=dtype).reshape(shape)
