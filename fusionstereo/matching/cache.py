"""Stage cache: results keyed by the stage's plugin, its parameters and its inputs' keys.

In memory (least recently used first out, bounded in bytes) and, when a folder is given or
FUSIONSTEREO_CACHE_DIR is set, on disk as pickle files shared between processes (written atomically).
"""
from __future__ import annotations

import hashlib
import os
import pickle
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable


def make_key(*parts: str) -> str:
    return hashlib.sha1("\x1f".join(parts).encode()).hexdigest()[:24]


def _nbytes(value: Any) -> int:
    total = 0
    for v in (value.__dict__.values() if hasattr(value, "__dict__") else [value]):
        total += getattr(v, "nbytes", 0)
    return max(total, 64)


class StageCache:
    def __init__(self, max_bytes: int = 2 << 30, folder: str | os.PathLike | None = None,
                 enabled: bool = True, max_disk_item: int = 64 << 20):
        self.max_bytes = max_bytes
        self.folder = Path(folder) if folder else None
        self.enabled = enabled
        # per-pixel score volumes (hundreds of MB) cost more to write and read than to compute
        self.max_disk_item = max_disk_item
        self._mem: OrderedDict[str, tuple[Any, int]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def get_or_compute(self, stage: str, key: str, compute: Callable[[], Any]) -> Any:
        if not self.enabled:
            return compute()
        full = f"{stage}-{key}"
        with self._lock:
            if full in self._mem:
                self._mem.move_to_end(full)
                self.hits += 1
                return self._mem[full][0]
        if self.folder is not None:
            path = self.folder / f"{full}.pkl"
            if path.is_file():
                try:
                    with open(path, "rb") as f:
                        value = pickle.load(f)
                    self._put(full, value)
                    self.hits += 1
                    return value
                except (OSError, pickle.UnpicklingError, EOFError):
                    pass  # a torn file from a killed process: recompute
        self.misses += 1
        value = compute()
        self._put(full, value)
        if self.folder is not None and _nbytes(value) <= self.max_disk_item:
            self.folder.mkdir(parents=True, exist_ok=True)
            tmp = self.folder / f".{full}.{os.getpid()}.tmp"
            with open(tmp, "wb") as f:
                pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, self.folder / f"{full}.pkl")
        return value

    def _put(self, full: str, value: Any) -> None:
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
        _default = StageCache(folder=os.environ.get("FUSIONSTEREO_CACHE_DIR") or None)
    return _default
