"""Scratch volumes that a match hands back when it is done, for the next match to reuse.

A match allocates a few volumes of a pair's size (each cost's scores, the fused input, the
8-bit costs and path sums of SGM): 95 MB apiece at 741 x 500 with 64 disparities. The C
library maps every allocation this large afresh and the kernel zeroes its pages again on
first touch, which costs 0.15 to 0.5 ms per megabyte here, and far more when the kernel
first compacts memory for the huge pages numpy asks for: some 60 ms a match at that size,
more than some whole stages, and seconds at 6 megapixels. ``empty_volume`` serves a request
from an idle volume of the same size when there is one, as OpenCV's StereoSGBM keeps its
buffer between calls.

A volume is idle when nothing but this module refers to it (its reference count), so an
array a caller still holds, or a view of it, is never handed out twice. A request that no
idle volume fits lets every idle one go before it allocates: the sizes of a match repeat
from one match (or strip) to the next, and when they change the volumes of the old sizes
are of no more use, so what is kept never exceeds what the last match held at once.
Requests smaller than ``MIN_BYTES`` go to ``np.empty`` (the C library recycles those
itself), and so do ones larger than ``MAX_BYTES``. ``release()`` lets the idle volumes go;
``FUSIONSTEREO_REUSE_BUFFERS=0`` turns reuse off.
"""
from __future__ import annotations

import math
import mmap
import os
import sys
import threading

import numpy as np

MIN_BYTES = 32 << 20
MAX_BYTES = 4 << 30
_lock = threading.Lock()
_pool: list[np.ndarray] = []         # uint8 blocks, least recently handed out first
_counts = {"allocated": 0, "reused": 0}
_ENABLED = os.environ.get("FUSIONSTEREO_REUSE_BUFFERS", "1") != "0"


def _count(block: np.ndarray) -> int:
    return sys.getrefcount(block)


def _probe(block: np.ndarray) -> int:
    return _count(block)             # as deep in calls as _idle's count


def _baseline() -> int:
    # the count of a block nobody uses, seen the way _idle sees one: held by a list and
    # by the caller's name (the interpreter's own references vary between versions)
    pool = [np.empty(1, np.uint8)]
    block = pool[0]
    return _probe(block)


_BASELINE = _baseline()


def _idle(block: np.ndarray) -> bool:
    return _count(block) <= _BASELINE


def _anonymous(nbytes: int) -> mmap.mmap:
    """A private anonymous mapping: mmap's default is a shared one, which a forked worker
    would write into together with its parent."""
    if hasattr(mmap, "MAP_PRIVATE"):
        return mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    return mmap.mmap(-1, nbytes)        # Windows: a mapping of the page file, not inherited


def empty_volume(shape, dtype=np.float32) -> np.ndarray:
    """An uninitialised C-contiguous array, as ``np.empty(shape, dtype)``, reusing an idle
    volume of the same byte size where there is one.

    Parameters
    ----------
    shape : tuple of int
    dtype : numpy dtype

    Returns
    -------
    ndarray of ``shape`` and ``dtype``; its values are whatever the last user left.
    """
    dtype = np.dtype(dtype)
    shape = (int(shape),) if np.isscalar(shape) else tuple(int(s) for s in shape)
    nbytes = math.prod(shape) * dtype.itemsize
    if not _ENABLED or nbytes < MIN_BYTES or nbytes > MAX_BYTES:
        return np.empty(shape, dtype)
    with _lock:
        found = None
        for i in range(len(_pool)):
            block = _pool[i]
            if block.nbytes == nbytes and _idle(block):
                found = _pool.pop(i)
                _counts["reused"] += 1
                break
            del block
        if found is None:
            _evict()
            # an anonymous mapping of its own, not np.empty: numpy asks the kernel for huge
            # pages for large arrays, and where free ones are scarce the kernel compacts
            # memory on first touch (8 s for 660 MB here, against 0.35 s in plain pages)
            found = np.frombuffer(_anonymous(nbytes), np.uint8)
            _counts["allocated"] += 1
        _pool.append(found)
        return found.view(dtype).reshape(shape)


def _evict() -> int:
    """Drop every idle block; returns the bytes let go."""
    freed = 0
    for i in range(len(_pool) - 1, -1, -1):
        block = _pool[i]
        if _idle(block):
            freed += block.nbytes
            del block
            _pool.pop(i)
            continue
        del block
    return freed


def release() -> int:
    """Let every idle volume go (arrays still in use stay with their users); returns the
    bytes let go."""
    with _lock:
        return _evict()


def held() -> tuple[int, int]:
    """(bytes in use, bytes idle) of the volumes this module has handed out."""
    with _lock:
        idle = []
        for i in range(len(_pool)):
            block = _pool[i]
            idle.append(_idle(block))
            del block
        return (sum(b.nbytes for b, i in zip(_pool, idle) if not i),
                sum(b.nbytes for b, i in zip(_pool, idle) if i))


def counts() -> dict:
    """How many requests this module served with a new block (``allocated``) and with an
    idle one (``reused``) since the process started."""
    with _lock:
        return dict(_counts)
