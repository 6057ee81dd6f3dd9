"""Scratch volumes: reused only when nobody holds them (or a view of them)."""
import os

import numpy as np
import pytest

from fusionstereo import empty_volume
from fusionstereo.matching import buffers


def test_a_volume_is_reused_only_once_nothing_refers_to_it():
    buffers.release()
    n = buffers.MIN_BYTES // 4
    a = empty_volume((2, n // 2), np.float32)
    assert a.shape == (2, n // 2) and a.dtype == np.float32 and a.flags.c_contiguous
    b = empty_volume((n,), np.int32)                  # a is in use: a block of its own
    assert not np.shares_memory(a, b)
    view = a[1, ::3]
    del a
    c = empty_volume((n,), np.float32)                # a's view is alive: still in use
    assert not np.shares_memory(c, view)
    del view
    d = empty_volume((4, n // 4), np.uint32)          # same bytes, another shape and dtype
    assert d.shape == (4, n // 4) and d.dtype == np.uint32
    assert buffers.held() == (3 * d.nbytes, 0)        # b, c, d; a's block went to d
    del b, c, d
    assert buffers.held() == (0, 3 * n * 4)
    assert buffers.release() == 3 * n * 4 and buffers.held() == (0, 0)


def test_a_new_match_lets_the_last_ones_unclaimed_volumes_go_and_huge_ones_are_not_kept(
        monkeypatch):
    buffers.release()
    small = empty_volume((10, 10), np.float64)
    assert small.shape == (10, 10) and buffers.held() == (0, 0)
    m = buffers.MIN_BYTES
    buffers.begin_match()
    kept = empty_volume((m,), np.uint8)
    idle = [empty_volume((m,), np.uint8) for _ in range(2)]
    del idle
    assert buffers.held() == (m, 2 * m)
    other = empty_volume((m + 1,), np.uint8)          # a new size in the same match: kept
    assert buffers.held() == (2 * m + 1, 2 * m)
    del other
    buffers.begin_match()
    again = empty_volume((m,), np.uint8)              # claims one of the idle m blocks
    assert buffers.held() == (2 * m, m + m + 1)
    new = empty_volume((m + 2,), np.uint8)            # no idle block fits: the last match's
    assert buffers.held() == (3 * m + 2, 0)           # unclaimed ones go, not this one's
    del again
    buffers.begin_match()
    newer = empty_volume((m + 3,), np.uint8)          # again is the last match's, unclaimed
    assert buffers.held() == (3 * m + 5, 0)
    # beyond the cap the least recently handed out idle volumes go, this match's too
    del newer                                         # idle, claimed by this match
    monkeypatch.setattr(buffers, "_cap", lambda: float(4 * m + 5))
    newest = empty_volume((2 * m,), np.uint8)         # 5 m + 5 bytes would pass the cap
    assert buffers.held() == (m + (m + 2) + 2 * m, 0)
    monkeypatch.setattr(buffers, "MAX_BYTES", 3 * m)
    huge = empty_volume((4 * m,), np.uint8)           # beyond MAX_BYTES: a plain array
    assert buffers.held() == (4 * m + 2, 0) and huge.size == 4 * m
    del kept, new, newest
    assert buffers.release() == 4 * m + 2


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
    for block in buffers._pool:                # numbers no stage would leave there
        block[:] = 201
    del block
    again = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    assert buffers.held() == (0, idle)          # nothing new allocated
    assert np.array_equal(first.values, again.values, equal_nan=True)
    buffers.release()


@pytest.mark.parametrize("rows", [25, 40])
def test_in_strips_the_volumes_of_one_strip_serve_the_next_and_the_next_match(
        registry, monkeypatch, rows):
    from fusionstereo.matching.cache import StageCache
    from fusionstereo.matching.pipeline import Pipeline

    pair = registry.create("dataset", "synthetic", {"width": 200, "height": 150,
                                                    "max_disparity": 30, "seeds": [2]}).load("seed-2")
    cfg = registry.get("matcher", "fusion").default_pipeline()
    whole = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    monkeypatch.setattr(buffers, "MIN_BYTES", 1 << 16)
    buffers.release()
    before = buffers.counts()
    strips = Pipeline(cfg, cache=StageCache(enabled=False), rows=rows).run(pair)
    assert np.array_equal(strips.values, whole.values, equal_nan=True)
    after = buffers.counts()
    # 150 rows in strips of 25 (six) or of 40 (four, the last one overlapping the third):
    # every strip is as tall as the others and is scored with margins as tall, so the
    # first strip's census, zncc, gradient-sad and fused volumes serve all the others; SGM
    # makes its 8-bit costs and its sums
    n = -(-150 // rows)
    assert after["allocated"] - before["allocated"] == 1 + 4 + 1
    assert after["reused"] - before["reused"] == 4 * (n - 1)
    # the next match of that size finds every volume it needs, the sums among them
    again = Pipeline(cfg, cache=StageCache(enabled=False), rows=rows).run(pair)
    assert buffers.counts()["allocated"] == after["allocated"]
    assert np.array_equal(again.values, whole.values, equal_nan=True)
    buffers.release()


def test_every_cost_writes_its_whole_volume(registry, monkeypatch):
    # a reused volume holds the last user's numbers: a score that left any entry unwritten
    # would show them. Every idle block is filled with a value no score takes before scoring.
    from fusionstereo import Support

    monkeypatch.setattr(buffers, "MIN_BYTES", 1 << 10)
    pair = registry.create("dataset", "synthetic", {"width": 64, "height": 48, "max_disparity": 6,
                                                    "seeds": [3]}).load("seed-3")
    seg = registry.create("segmenter", "slic", {"n_segments": 40}).segment(pair.left)
    names = sorted(registry.names("cost"))
    assert {"census", "zncc", "nmi", "bt"} <= set(names)
    reused = buffers.counts()["reused"]
    for name in names:
        cost = registry.create("cost", name)
        for sup in (Support("pixels", radius=1, segmentation=seg), Support("segments", segmentation=seg)):
            buffers.release()
            first = cost.score(pair.left, pair.right, (-2, 7), sup).values.copy()
            for block in buffers._pool:
                block[:] = 77
            del block                    # else it holds the last block, which is then in use
            again = cost.score(pair.left, pair.right, (-2, 7), sup).values
            assert np.array_equal(first, again, equal_nan=True), f"{name} {sup.mode}"
    assert buffers.counts()["reused"] - reused >= 2 * len(names)
    buffers.release()


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork: the process executor's start")
def test_a_forked_worker_writes_into_its_own_copy():
    # a worker forked from a process with idle volumes reuses them: its writes must not
    # reach the parent's (a shared mapping would carry them over)
    buffers.release()
    a = empty_volume((buffers.MIN_BYTES,), np.uint8)
    a[:] = 1
    del a
    pid = os.fork()
    if pid == 0:                         # the worker
        b = empty_volume((buffers.MIN_BYTES,), np.uint8)
        b[:] = 9
        os._exit(0)
    os.waitpid(pid, 0)
    c = empty_volume((buffers.MIN_BYTES,), np.uint8)
    assert buffers.counts()["reused"] >= 1 and not (c == 9).any()
    del c
    buffers.release()


def test_reserved_volumes_are_made_ahead_and_serve_the_match_that_asks(monkeypatch):
    """reserve() makes the pooled volumes the pool lacks idle, in a thread, their pages
    faulted in; the match's requests take them (the one made meanwhile waited for), none is
    made twice, and what the pool already holds idle, or is too small to pool, is not made."""
    buffers.release()
    m = buffers.MIN_BYTES
    buffers.begin_match()
    spare = empty_volume((m,), np.uint8)
    del spare                                         # one idle m block already there
    before = buffers.counts()
    thread = buffers.reserve([((m,), np.uint8), ((m // 4,), np.float32), ((m // 2,), np.uint16),
                              ((2, m), np.uint8), ((10,), np.float64)])
    got = [empty_volume((m,), np.uint8), empty_volume((m // 4,), np.float32),
           empty_volume((2 * m,), np.uint8)]          # the last perhaps while being made
    thread.join()
    after = buffers.counts()
    # made: two m blocks (one m idle already) and the 2 m one; the 10 doubles are not pooled
    assert after["allocated"] - before["allocated"] == 3
    assert after["reused"] - before["reused"] == 3
    assert buffers.held() == (4 * m, m)               # one reserved m block left idle
    assert all(v.flags.writeable and not v.any() for v in got)   # fresh pages are zero
    assert buffers.reserve([((m,), np.uint8)]) is None          # the idle one serves it
    del got
    buffers.release()


def test_a_request_takes_the_room_of_a_larger_volume_this_match_let_go():
    buffers.release()
    m = buffers.MIN_BYTES
    buffers.begin_match()
    earlier = empty_volume((2 * m,), np.uint8)
    del earlier                                       # idle, but an earlier match's
    buffers.begin_match()
    big, bigger = empty_volume((2 * m,), np.uint8), empty_volume((3 * m,), np.uint8)
    assert buffers.held() == (5 * m, 0)               # the earlier block went to big
    held = empty_volume((m,), np.uint8)              # both in use: a block of its own
    assert not np.shares_memory(held, big) and not np.shares_memory(held, bigger)
    del held, big, bigger
    before = buffers.counts()
    sums = empty_volume((3 * m // 4,), np.uint16)    # the smallest larger idle one's room: 2 m
    costs = empty_volume((buffers.MIN_SHARE,), np.uint8)     # below MIN_BYTES, shared too: m
    assert buffers.counts() == {"allocated": before["allocated"], "reused": before["reused"] + 2}
    assert buffers.held() == (3 * m, 3 * m)           # the 3 m block stays idle
    sums[:] = 7
    costs[:] = 9
    assert (sums == 7).all()                          # the two rooms do not overlap
    small = empty_volume((buffers.MIN_SHARE // 2,), np.uint8)    # below both: np.empty
    assert buffers.held() == (3 * m, 3 * m) and small.size == buffers.MIN_SHARE // 2
    del sums, costs
    # a block made ahead for a request of its own is not another's room until it served it
    buffers.reserve([((4 * m,), np.uint8)]).join()
    before = buffers.counts()
    costs = empty_volume((7 * m // 2,), np.uint8)   # only the 4 m one is larger: a new one
    sums = empty_volume((4 * m,), np.uint8)
    assert buffers.counts()["allocated"] == before["allocated"] + 1
    assert buffers.held() == (15 * m // 2, 6 * m) and not np.shares_memory(costs, sums)
    del sums, costs
    assert buffers.release() == 27 * m // 2


def test_a_one_shot_match_fuses_over_its_own_scores_with_the_same_map(registry):
    from fusionstereo.matching.cache import StageCache, one_shot_cache
    from fusionstereo.matching.pipeline import Pipeline

    pair = registry.create("dataset", "synthetic", {"width": 400, "height": 300,
                                                    "max_disparity": 80, "seeds": [2]}).load("seed-2")
    cfg = registry.get("matcher", "fusion").default_pipeline()
    made = []
    for cache in (StageCache(), one_shot_cache()):
        buffers.release()
        before = buffers.counts()
        made.append(Pipeline(cfg, cache=cache).run(pair))
        made[-1].counts = {k: buffers.counts()[k] - before[k] for k in before}
        del cache
    kept, own = made
    assert np.array_equal(kept.values, own.values, equal_nan=True)
    # a cache keeps the three costs' volumes: the fused one is a fourth (each made ahead and
    # taken once); a one-shot match writes it over one of its costs', and SGM's 8-bit costs
    # and sums take the other two costs' room
    assert kept.counts == {"allocated": 4, "reused": 4}
    assert own.counts == {"allocated": 3, "reused": 3 + 2}
    buffers.release()
