"""Stage cache: results keyed by the stage's plugin, its parameters and its inputs' keys.

In memory (least recently used first out, bounded in bytes) and, when a folder is given or
FUSIONSTEREO_CACHE_DIR is set, on disk, shared between processes (written atomically).

On disk an entry is data only: an ``.npz`` of the value's arrays, read with
``allow_pickle=False``, and its JSON metadata (format, stage, key, type, every array's shape
and dtype, the scalars). Nothing read can run code, since a folder shared between processes
or left by a killed study may hold anything. An entry is used only when its metadata names
this stage and key, its arrays are what the metadata says and the stage's own check passes
(a segmentation the image's size, scores over the disparities asked); any other file is
ignored with a note on stderr and the stage computed again. A write that fails (disk full, a
read-only folder) is skipped with a note: the cache saves time, never fails a run.
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import json
import os
import sys
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .types import Scores, Segmentation

FORMAT = 1
# the types a stage may store on disk, by name: nothing else is built from a file
TYPES = {"Segmentation": Segmentation, "Scores": Scores}


def make_key(*parts: str) -> str:
    return hashlib.sha1("\x1f".join(parts).encode()).hexdigest()[:24]


def source_digest(packages=None) -> str:
    """The sha1 of every Python source of ``packages`` (found, not imported), in path order;
    by default this package and every package an installed plugin's entry point names:
    what a figure a script keeps across runs follows from, so that a change of the code
    measures it again."""
    if packages is None:
        from importlib.metadata import entry_points  # deferred: only scripts that keep figures
        from ..plugin.registry import GROUP  # deferred: as above
        packages = ["fusionstereo", *sorted({ep.module.split(".")[0]
                                             for ep in entry_points(group=GROUP)} - {"fusionstereo"})]
    h = hashlib.sha1()
    for name in packages:
        spec = importlib.util.find_spec(name)
        for folder in spec.submodule_search_locations or []:
            for f in sorted(Path(folder).rglob("*.py")):
                h.update(f.read_bytes())
    return h.hexdigest()


def _nbytes(value: Any) -> int:
    total = 0
    for v in (value.__dict__.values() if hasattr(value, "__dict__") else [value]):
        total += getattr(v, "nbytes", 0)
    return max(total, 64)


def encode(value: Any, stage: str, key: str) -> tuple[dict, dict] | None:
    """(arrays, metadata) of a value of TYPES; None for a value that has no data-only form."""
    name = type(value).__name__
    if TYPES.get(name) is not type(value):
        return None
    arrays, scalars = {}, {}
    for f in dataclasses.fields(value):
        v = getattr(value, f.name)
        if isinstance(v, np.ndarray):
            if v.dtype.hasobject:
                return None
            arrays[f.name] = v
        elif v is None or isinstance(v, (bool, int, float, str)):
            scalars[f.name] = v
        else:
            return None
    meta = {"format": FORMAT, "stage": stage, "key": key, "type": name, "scalars": scalars,
            "arrays": {k: {"shape": list(a.shape), "dtype": a.dtype.str} for k, a in arrays.items()}}
    return arrays, meta


def decode(z, stage: str, key: str) -> Any:
    """The value of an opened ``.npz`` entry; ValueError saying why it is not this entry."""
    if "__meta__" not in z.files:
        raise ValueError("no metadata")
    meta = json.loads(str(z["__meta__"][()]))
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError("not an entry of this format")
    if meta.get("stage") != stage or meta.get("key") != key:
        raise ValueError(f"metadata names {meta.get('stage')}-{meta.get('key')}, not this entry")
    cls = TYPES.get(meta.get("type"))
    if cls is None:
        raise ValueError(f"type {meta.get('type')!r} is not one a stage stores")
    fields = {f.name for f in dataclasses.fields(cls)}
    arrays, scalars = meta.get("arrays") or {}, meta.get("scalars") or {}
    if set(arrays) | set(scalars) != fields or set(arrays) & set(scalars):
        raise ValueError(f"fields {sorted(set(arrays) | set(scalars))}, {cls.__name__} has {sorted(fields)}")
    values = dict(scalars)
    for name, spec in arrays.items():
        a = z[name]
        if list(a.shape) != spec.get("shape") or a.dtype.str != spec.get("dtype"):
            raise ValueError(f"array {name} is {a.dtype.str} {list(a.shape)}, the metadata says "
                             f"{spec.get('dtype')} {spec.get('shape')}")
        values[name] = a
    return cls(**values)


def _note(line: str) -> None:
    print(f"fusionstereo: stage cache: {line}", file=sys.stderr, flush=True)


class StageCache:
    def __init__(self, max_bytes: int = 2 << 30, folder: str | os.PathLike | None = None,
                 enabled: bool = True, max_disk_item: int = 64 << 20, memory: bool = True):
        self.max_bytes = max_bytes
        self.folder = Path(folder) if folder else None
        self.enabled = enabled
        # False: nothing kept in memory (a process that matches once reads nothing again)
        self.memory = memory
        # per-pixel score volumes (hundreds of MB) cost more to write and read than to compute
        self.max_disk_item = max_disk_item
        self._mem: OrderedDict[str, tuple[Any, int]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self.hits = self.misses = 0
        self.writable = True            # False after a write failed: no more attempts
        self._noted: set[str] = set()

    def get_or_compute(self, stage: str, key: str, compute: Callable[[], Any],
                       check: Callable[[Any], str | None] | None = None) -> Any:
        """The stage's value for ``key``: from memory, from the folder, or ``compute()``.

        ``check(value)`` says what is wrong with a value read from the folder (None: nothing),
        for what the metadata cannot know: the shape the stage's inputs call for."""
        if not self.enabled:
            return compute()
        full = f"{stage}-{key}"
        with self._lock:
            if full in self._mem:
                self._mem.move_to_end(full)
                self.hits += 1
                return self._mem[full][0]
        if self.folder is not None:
            value = self._read(stage, key, check)
            if value is not None:
                self._put(full, value)
                self.hits += 1
                return value
        self.misses += 1
        value = compute()
        self._put(full, value)
        if self.folder is not None and self.writable and _nbytes(value) <= self.max_disk_item:
            self._write(stage, key, value)
        return value

    def _read(self, stage: str, key: str, check) -> Any:
        path = self.folder / f"{stage}-{key}.npz"
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                value = decode(z, stage, key)
            problem = check(value) if check is not None else None
            if problem:
                raise ValueError(problem)
            return value
        except Exception as exc:   # anything in a file from outside: ignore it, compute again
            if str(path) not in self._noted:
                self._noted.add(str(path))
                _note(f"{path}: not a valid entry ({type(exc).__name__}: {exc}); ignored, "
                      "computed again")
            return None

    def _write(self, stage: str, key: str, value: Any) -> None:
        encoded = encode(value, stage, key)
        if encoded is None:
            return
        arrays, meta = encoded
        tmp = self.folder / f".{stage}-{key}.{os.getpid()}.{threading.get_ident()}.tmp.npz"
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            with open(tmp, "wb") as f:
                np.savez(f, __meta__=np.array(json.dumps(meta)), **arrays)
            os.replace(tmp, self.folder / f"{stage}-{key}.npz")
        except OSError as exc:
            self.writable = False
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            _note(f"cannot write to {self.folder} ({exc.strerror or exc}); stages are kept in "
                  "memory only from now on")

    def _put(self, full: str, value: Any) -> None:
        if not self.memory:
            return
        size = _nbytes(value)
        with self._lock:
            if full in self._mem:
                return
            self._mem[full] = (value, size)
            self._bytes += size
            while self._bytes > self.max_bytes and len(self._mem) > 1:
                _, (_, s) = self._mem.popitem(last=False)
                self._bytes -= s

    def clear(self) -> None:
        with self._lock:
            self._mem.clear()
            self._bytes = 0
            self.hits = self.misses = 0


_default: StageCache | None = None


def default_cache() -> StageCache:
    global _default
    if _default is None:
        _default = StageCache(folder=_folder())
    return _default


def _folder() -> str | None:
    """The folder the stage cache keeps on disk: ``FUSIONSTEREO_CACHE_DIR``, or none."""
    return os.environ.get("FUSIONSTEREO_CACHE_DIR") or None


def one_shot_cache() -> StageCache:
    """The cache of a process that matches one pair: the folder of ``default_cache``'s,
    nothing kept in memory, so that the match owns its score volumes (and may reuse them)."""
    return StageCache(folder=_folder(), memory=False)
