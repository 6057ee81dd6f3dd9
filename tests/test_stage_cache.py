"""The on-disk stage cache holds data only: nothing planted in it runs or is used, a damaged,
foreign or wrong-shape entry is computed again with a note, and a write that fails never
fails the match."""
import errno
import json
import os
import pickle

import numpy as np
import pytest

from fusionstereo.matching.cache import StageCache, encode, make_key
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo.matching.types import Segmentation, array_key

CONFIG = {"support": {"mode": "segments"}, "segmenter": {"plugin": "grid", "n_segments": 40},
          "costs": {"sad": {}}}


class Planted:
    """Unpickling this runs a shell command that leaves a marker file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def segment_key(pipeline, image):
    return make_key(pipeline.segmenter.cache_token(), array_key(image))


def test_entries_round_trip_as_data_and_a_second_process_reads_them(tmp_path, shift_pair):
    first = Pipeline(CONFIG, cache=StageCache(folder=tmp_path)).run(shift_pair).values
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files and all(f.endswith(".npz") for f in files)
    with np.load(tmp_path / files[0], allow_pickle=False) as z:      # numpy's format, no pickle
        meta = json.loads(str(z["__meta__"][()]))
    assert meta["format"] == 1 and meta["stage"] in ("segment", "score")
    cache = StageCache(folder=tmp_path)
    again = Pipeline(CONFIG, cache=cache).run(shift_pair).values
    np.testing.assert_array_equal(first, again)
    assert cache.hits == 2 and cache.misses == 0                      # segment and score read back


def test_a_planted_pickle_is_neither_executed_nor_used(tmp_path, shift_pair, capfd):
    marker = tmp_path / "ran"
    folder = tmp_path / "cache"
    folder.mkdir()
    pipeline = Pipeline(CONFIG, cache=StageCache(folder=folder))
    key = segment_key(pipeline, shift_pair.left)
    payload = pickle.dumps(Planted(marker))
    (folder / f"segment-{key}.pkl").write_bytes(payload)             # where the cache read before
    (folder / f"segment-{key}.npz").write_bytes(payload)             # a pickle named as an entry
    out = pipeline.run(shift_pair).values
    want = Pipeline(CONFIG, cache=StageCache(enabled=False)).run(shift_pair).values
    np.testing.assert_array_equal(out, want)
    assert not marker.exists(), "the planted pickle ran"
    notes = [line for line in capfd.readouterr().err.splitlines() if "stage cache" in line]
    assert len(notes) == 1 and f"segment-{key}.npz" in notes[0] and "computed again" in notes[0]
    # the planted entry is replaced by the computed one, which the next process uses
    with np.load(folder / f"segment-{key}.npz", allow_pickle=False) as z:
        assert json.loads(str(z["__meta__"][()]))["key"] == key


def _entry(path, value, stage, key, **extra):
    arrays, meta = encode(value, stage, key)
    np.savez(path, __meta__=np.array(json.dumps(meta)), **{**arrays, **extra})


@pytest.mark.parametrize("case", ["object-array", "foreign", "wrong-shape", "torn", "lying-metadata"])
def test_a_bad_entry_is_ignored_and_computed_again(tmp_path, shift_pair, capfd, case):
    pipeline = Pipeline(CONFIG, cache=StageCache(folder=tmp_path))
    key = segment_key(pipeline, shift_pair.left)
    path = tmp_path / f"segment-{key}.npz"
    H, W = shift_pair.shape
    good = Segmentation(np.zeros((H, W), np.int32), 1)
    if case == "object-array":          # this key's metadata, the labels pickled objects
        arrays, meta = encode(good, "segment", key)
        np.savez(path, __meta__=np.array(json.dumps(meta)), n=np.array(1),
                 labels=np.array([Planted(tmp_path / "ran")], dtype=object))
    elif case == "foreign":             # a valid entry of another key
        _entry(path, good, "segment", "0" * 24)
    elif case == "wrong-shape":         # this key, labels of another image size
        _entry(path, Segmentation(np.zeros((H + 1, W), np.int32), 1), "segment", key)
    elif case == "torn":                # a killed writer's half file
        _entry(path, good, "segment", key)
        path.write_bytes(path.read_bytes()[:200])
    else:                               # metadata that does not describe the arrays
        arrays, meta = encode(good, "segment", key)
        meta["arrays"]["labels"]["shape"] = [1, 1]
        np.savez(path, __meta__=np.array(json.dumps(meta)), **arrays)
    seg = pipeline.segment(shift_pair.left)
    want = pipeline.segmenter.segment(shift_pair.left)
    np.testing.assert_array_equal(seg.labels, want.labels)
    assert not (tmp_path / "ran").exists()
    err = capfd.readouterr().err
    assert err.count("stage cache") == 1 and "ignored, computed again" in err, err


def test_a_cache_write_that_fails_is_skipped_with_a_note(tmp_path, shift_pair, capfd, monkeypatch):
    (tmp_path / "afile").write_text("x")
    want = Pipeline(CONFIG, cache=StageCache(enabled=False)).run(shift_pair).values
    # a folder that cannot be made (its parent is a file), then a full disk
    cache = StageCache(folder=tmp_path / "afile" / "cache")
    np.testing.assert_array_equal(Pipeline(CONFIG, cache=cache).run(shift_pair).values, want)
    assert not cache.writable
    full = StageCache(folder=tmp_path / "full")

    def no_space(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "savez", no_space)
    np.testing.assert_array_equal(Pipeline(CONFIG, cache=full).run(shift_pair).values, want)
    assert not full.writable and not any((tmp_path / "full").iterdir())   # no torn file left
    notes = [line for line in capfd.readouterr().err.splitlines() if "stage cache" in line]
    assert len(notes) == 2 and "cannot write" in notes[0] and "No space left" in notes[1]


def test_match_with_a_planted_cache_dir_runs_nothing_and_says_one_line(tmp_path, monkeypatch, capsys):
    """FUSIONSTEREO_CACHE_DIR, documented for sharing between processes: every file in it a
    pickle that would run a command; the match gives the uncached result, with a note per
    entry it could not use, and exits 0."""
    from fusionstereo.cli import main
    from fusionstereo.matching import cache

    marker = tmp_path / "ran"
    folder = tmp_path / "cache"
    cfg = tmp_path / "c.toml"
    cfg.write_text('[pipeline]\nreplace = true\nsupport = { mode = "segments" }\n'
                   'segmenter = { plugin = "grid", n_segments = 40 }\ncosts = { sad = {} }\n')
    args = ["match", "--dataset", "synthetic", "--dataset-param", "width=64",
            "--dataset-param", "height=48", "--config", str(cfg), "--json"]
    monkeypatch.setenv("FUSIONSTEREO_CACHE_DIR", str(folder))

    def run():
        monkeypatch.setattr(cache, "_default", None)     # a new process's cache
        code = main(args)
        out = capsys.readouterr()
        return code, json.loads(out.out), [line for line in out.err.splitlines() if line.strip()]

    code, clean, _ = run()
    entries = sorted(folder.glob("*.npz"))
    assert code == 0 and len(entries) == 2
    for p in entries:
        p.write_bytes(pickle.dumps(Planted(marker)))
    code, planted, notes = run()
    assert code == 0 and not marker.exists()
    assert len(notes) == 2 and all("not a valid entry" in n for n in notes), notes
    assert planted["bad1"] == clean["bad1"]


def test_match_with_an_unwritable_cache_dir_says_one_line_and_succeeds(tmp_path, monkeypatch, capsys):
    from fusionstereo.cli import main
    from fusionstereo.matching import cache

    (tmp_path / "afile").write_text("x")
    before = (tmp_path / "afile").read_bytes()
    monkeypatch.setenv("FUSIONSTEREO_CACHE_DIR", str(tmp_path / "afile" / "cache"))
    monkeypatch.setattr(cache, "_default", None)
    code = main(["match", "--dataset", "synthetic", "--dataset-param", "width=64",
                 "--dataset-param", "height=48", "--matcher", "fusion:single-sad", "--json"])
    out = capsys.readouterr()
    lines = [line for line in out.err.splitlines() if line.strip()]
    assert code == 0 and "bad1" in json.loads(out.out)
    assert len(lines) == 1 and "cannot write to" in lines[0] and "afile" in lines[0], lines
    assert (tmp_path / "afile").read_bytes() == before


def test_a_cache_without_memory_keeps_nothing_it_computed(tmp_path):
    from fusionstereo.matching.cache import StageCache

    calls = []
    cache = StageCache(memory=False)
    for _ in range(2):
        assert cache.get_or_compute("score", "k", lambda: calls.append(1) or np.ones(3)).sum() == 3
    assert len(calls) == 2 and cache.misses == 2


def test_the_source_digest_follows_every_python_source_of_the_packages(tmp_path, monkeypatch):
    """A script's kept figures are measured again when any source changes, not otherwise."""
    from fusionstereo.matching.cache import source_digest
    pkg = tmp_path / "digest_pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "k.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = source_digest(("digest_pkg",))
    assert source_digest(("digest_pkg",)) == first
    (pkg / "notes.txt").write_text("not a source")
    assert source_digest(("digest_pkg",)) == first
    (pkg / "sub" / "k.py").write_text("X = 2\n")
    assert source_digest(("digest_pkg",)) != first
    assert source_digest() != source_digest(("digest_pkg",))
