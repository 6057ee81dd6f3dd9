"""Scratch volumes: reused only when nobody holds them (or a view of them)."""
import numpy as np

from fusionstereo import empty_volume
from fusionstereo.matching import buffers


def test_a_volume_is_reused_only_once_nothing_refers_to_it():
    buffers.release()
    n = buffers.MIN_BYTES // 4
    a = empty_volume((2, n // 2), np.float32)
    assert a.shape == (2, n // 2) and a.dtype == np.float32 and a.flags.c_contiguous
    a[:] = 7.0
    b = empty_volume((n,), np.int32)                  # a is in use: a block of its own
    assert not np.shares_memory(a, b)
    view = a[1, ::3]
    del a
    c = empty_volume((n,), np.float32)                # a's view is alive: still in use
    assert not np.shares_memory(c, view)
    del view, c
    d = empty_volume((4, n // 4), np.uint32)          # same bytes, another shape and dtype
    assert d.shape == (4, n // 4) and d.dtype == np.uint32
    assert buffers.held() == (2 * d.nbytes, d.nbytes)  # b and d in use, one block idle
    del b, d
    assert buffers.held() == (0, 3 * n * 4)
    assert buffers.release() == 3 * n * 4 and buffers.held() == (0, 0)


def test_small_and_huge_requests_are_plain_arrays_and_idle_bytes_are_capped(monkeypatch):
    buffers.release()
    small = empty_volume((10, 10), np.float64)
    assert small.shape == (10, 10) and buffers.held() == (0, 0)
    monkeypatch.setattr(buffers, "IDLE_BYTES", 3 * buffers.MIN_BYTES)
    blocks = [empty_volume((buffers.MIN_BYTES + k,), np.uint8) for k in range(3)]
    assert buffers.held() == (sum(b.nbytes for b in blocks), 0)
    del blocks
    big = empty_volume((buffers.MIN_BYTES * 2,), np.uint8)    # makes room: the oldest go
    assert buffers.held()[0] == big.nbytes
    assert sum(buffers.held()) <= 3 * buffers.MIN_BYTES
    del big
    huge = empty_volume((4 * buffers.MIN_BYTES,), np.uint8)   # beyond the cap: not kept
    assert buffers.held()[0] == 0 and huge.size == 4 * buffers.MIN_BYTES
    buffers.release()


def test_a_match_hands_its_volumes_back(registry):
    buffers.release()
    from fusionstereo.matching.cache import StageCache
    from fusionstereo.matching.pipeline import Pipeline

    pair = registry.create("dataset", "synthetic", {"width": 400, "height": 300,
                                                    "max_disparity": 80, "seeds": [2]}).load("seed-2")
    cfg = registry.get("matcher", "fusion").default_pipeline()
    first = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    in_use, idle = buffers.held()
    assert in_use == 0 and idle > 0            # census, zncc, the fused input, SGM's sums
    again = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    assert sum(buffers.held()) == idle          # nothing new allocated
    assert np.array_equal(first.values, again.values, equal_nan=True)
    buffers.release()
