"""Scratch volumes that a match hands back when it is done, for the next match to reuse.

A match allocates a few volumes of a pair's size (each cost's scores, the fused input, SGM's
costs and sums), and the system zeroes a large allocation's pages afresh on first touch,
which costs more than some whole stages. ``empty_volume`` serves a request from an idle
volume of the same size (as OpenCV's StereoSGBM keeps its buffer between calls), else from
the room of the smallest larger one this match let go (its fused scores' for SGM's costs and
sums; from ``MIN_SHARE``). A volume is idle when nothing but this module refers to it, so an
array a caller still holds is never handed out twice.

The pool keeps what the current match (``begin_match()``) has asked for: a request that no
idle volume fits lets go only the idle volumes this match has not claimed. What is kept is
bounded by ``CAP_FRACTION`` of the physical memory (least recently used go first); others go
to ``np.empty``: below ``MIN_BYTES`` (unshared), above ``MAX_BYTES``, or all with
``FUSIONSTEREO_REUSE_BUFFERS=0``. ``release()`` lets the idle ones go; ``reserve`` makes some ahead.
"""
from __future__ import annotations

import math
import mmap
import os
import sys
import threading
from collections import Counter

import numpy as np

MIN_BYTES = 32 << 20
MIN_SHARE = 8 << 20
MAX_BYTES = 4 << 30
CAP_FRACTION = 0.5
_lock = threading.Condition()        # waited on for a volume that reserve() is making
_pending: Counter = Counter()        # byte size -> volumes of that size reserve() is making
_pool: list[np.ndarray] = []         # uint8 blocks, least recently handed out first
_match: list[int] = []               # the match that last claimed each block of _pool
_promised: set[int] = set()          # ids of blocks reserve() made, not yet handed out
_current = [0]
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


def _anonymous(nbytes: int, populate: bool = False) -> mmap.mmap:
    """A private anonymous mapping: mmap's default is a shared one, which a forked worker
    would write into together with its parent. ``populate``: its pages made at once, by
    the system (MAP_POPULATE, where there is one), not on first touch."""
    if hasattr(mmap, "MAP_PRIVATE"):
        flags = mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS
        if populate:
            flags |= getattr(mmap, "MAP_POPULATE", 0)
        return mmap.mmap(-1, nbytes, flags=flags)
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
    if not _ENABLED or nbytes < min(MIN_SHARE, MIN_BYTES) or nbytes > MAX_BYTES:
        return np.empty(shape, dtype)
    with _lock:
        found = _take(nbytes) if nbytes >= MIN_BYTES else None
        while found is None and _pending[nbytes]:
            _lock.wait()                # reserve() is making one of this size
            found = _take(nbytes)
        if found is None:
            room = _room(nbytes)
            if room is not None:        # stays in the pool, in use while the view lives
                _counts["reused"] += 1
                return room[:nbytes].view(dtype).reshape(shape)
        if found is None and nbytes < MIN_BYTES:
            return np.empty(shape, dtype)
        if found is None:
            _evict(before=_current[0])
            cap = _cap()
            if sum(b.nbytes for b in _pool) + nbytes > cap:
                _evict(limit=cap - nbytes)
            # an anonymous mapping of its own, not np.empty: numpy asks the kernel for huge
            # pages for large arrays, and where free ones are scarce the kernel compacts
            # memory on first touch, which takes seconds
            found = np.frombuffer(_anonymous(nbytes), np.uint8)
            _counts["allocated"] += 1
        _pool.append(found)
        _match.append(_current[0])
        return found.view(dtype).reshape(shape)


def volume_bytes(shape, dtype) -> int:
    """The bytes of a volume of ``shape`` and ``dtype``."""
    return math.prod(int(n) for n in shape) * np.dtype(dtype).itemsize


def _take(nbytes: int) -> np.ndarray | None:
    """An idle block of ``nbytes`` taken out of the pool (the lock held), or None."""
    for i in range(len(_pool)):
        block = _pool[i]
        if block.nbytes == nbytes and _idle(block):
            _match.pop(i)
            _counts["reused"] += 1
            _promised.discard(id(block))
            return _pool.pop(i)
        del block
    return None


def _room(nbytes: int) -> np.ndarray | None:
    """The smallest idle block larger than ``nbytes`` that the current match has claimed
    and used (the lock held: not one reserve() made for a request of its own), or None."""
    best = None
    for i in range(len(_pool)):
        block = _pool[i]
        if (block.nbytes > nbytes and _match[i] == _current[0] and id(block) not in _promised
                and _idle(block)
                and (best is None or block.nbytes < best.nbytes)):
            best = block
        del block
    return best


def reserve(volumes) -> threading.Thread | None:
    """Make the pooled volumes among ``volumes`` ((shape, dtype) each) that the pool lacks
    idle, in a thread of their own, their pages faulted in at once by the system; a request
    for one of them meanwhile waits for it. They belong to the current match
    (``begin_match``); nothing beyond the pool's cap. Returns the thread, or None when
    nothing is to be made.

    Touched page by page, a new volume costs its first writer 0.7 ms a MB (a first match's
    scoring on Motorcycle, 0.2 s), where a match starts with work that leaves a core idle
    (numba's import and set-up)."""
    sizes = [volume_bytes(shape, dtype) for shape, dtype in volumes]
    sizes = [n for n in sizes if MIN_BYTES <= n <= MAX_BYTES]
    if not _ENABLED or not sizes:
        return None
    with _lock:
        idle = Counter()
        for i in range(len(_pool)):
            block = _pool[i]
            if _idle(block):
                idle[block.nbytes] += 1
            del block
        need = []
        for n in sizes:
            if idle[n]:
                idle[n] -= 1
            else:
                need.append(n)
        if not need or sum(b.nbytes for b in _pool) + sum(need) > _cap():
            return None
        _pending.update(need)
        match = _current[0]

    def make():
        for n in need:
            block = None
            try:
                block = np.frombuffer(_anonymous(n, populate=True), np.uint8)
            except Exception:     # no room now, or any failure: the request makes its own
                pass
            finally:        # never left pending: a request waits for it
                with _lock:
                    if block is not None:
                        _pool.append(block)
                        _promised.add(id(block))
                        _match.append(match)
                        _counts["allocated"] += 1
                    _pending[n] -= 1
                    _lock.notify_all()
            del block

    thread = threading.Thread(target=make, name="fusionstereo-reserve", daemon=True)
    thread.start()
    return thread


def _cap() -> float:
    try:
        return CAP_FRACTION * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):       # no sysconf (Windows)
        return float(8 << 30)


def begin_match() -> None:
    """Start a match: the idle volumes that it does not claim may go when it needs new ones."""
    with _lock:
        _current[0] += 1


def _evict(before: int | None = None, limit: float = 0.0) -> int:
    """Drop idle blocks, least recently handed out first: those last claimed by a match
    before ``before`` (all, if None) until the pool holds at most ``limit`` bytes. Returns
    the bytes let go."""
    freed, total = 0, sum(b.nbytes for b in _pool)
    i = 0
    while i < len(_pool) and total > limit:
        block = _pool[i]
        if (before is None or _match[i] < before) and _idle(block):
            freed += block.nbytes
            total -= block.nbytes
            del block
            _promised.discard(id(_pool.pop(i)))
            _match.pop(i)
            continue
        del block
        i += 1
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
