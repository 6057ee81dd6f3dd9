"""numba's ``njit`` and ``prange``, with numba imported when the first kernel runs.

Importing numba is a fixed cost of every process that does (a large share of a cold start);
listing plugins, validating a study or building a pipeline runs no kernel. ``@njit(...)`` here
keeps the function and numba's options. The first call of a kernel imports numba and binds
the kernel's module: each deferred kernel there becomes numba's dispatcher in its place,
``numba.prange`` takes the place of ``prange``, and the modules whose kernels it names (by
name or as ``module.kernel``) are bound first. numba then compiles, or loads from its cache,
exactly what ``numba.njit`` would have, and only for the modules a run uses. Kernels defined
once numba is imported are numba's dispatchers from the start.

A kernel with no entry in numba's cache is compiled on its first call, seconds to a minute
each: the first compile of a process says so on stderr, once, and a kernel whose first
compile takes 20 s or more (``compile_seconds``, an option of ``njit`` here: its first
compile on a 2-core host) says so again with its estimate.
"""
from __future__ import annotations

import functools
import gc
import importlib
import importlib.util
import os
import sys
import threading
from types import ModuleType

from . import objsyms

_LOCK = threading.RLock()
_PENDING: dict[str, list[Kernel]] = {}    # module name -> its kernels not yet bound
_numba: ModuleType | None = None          # numba, once imported
_BOUND: list = []                         # every dispatcher bind() made, in order
_KERNELS: dict[int, Kernel] = {}           # id of a bound dispatcher -> its deferred kernel
COMPILE_SECONDS = 3.0                     # a kernel's first compile when it gives none
LONG_COMPILE = 20.0                       # said again for a compile this long
BLAS_MODULE = "scipy.linalg.cython_blas"  # what numba.np.arraymath imports to check for BLAS


def prange(*args):
    """numba's parallel range inside a kernel (``range`` when called from Python)."""
    return range(*args)


_PLACEHOLDER = prange


class Kernel:
    """A function numba compiles on first use; attributes not its own are the dispatcher's."""

    def __init__(self, fn, options: dict):
        functools.update_wrapper(self, fn)
        self.py_func = fn
        self.options = options
        self.dispatcher = None

    def __call__(self, *args, **kwargs):
        if self.dispatcher is None:
            bind(self.py_func.__module__)
        return self.dispatcher(*args, **kwargs)

    def __getattr__(self, name):
        if name.startswith("__") or name in ("py_func", "options", "dispatcher",
                                              "compile_seconds"):
            raise AttributeError(name)
        bind(self.py_func.__module__)
        return getattr(self.dispatcher, name)

    def __repr__(self):
        return f"<deferred numba kernel {self.py_func.__module__}.{self.py_func.__qualname__}>"


def njit(*args, compile_seconds: float = COMPILE_SECONDS, **options):
    """``numba.njit`` with the same options (``cache=True``, as the house asks), deferred;
    ``compile_seconds``: about how long its first compile takes (the notice's estimate)."""
    def wrap(fn):
        with _LOCK:
            if _numba is not None:
                dispatcher = _dispatcher(_numba, fn, options)
                _BOUND.append(dispatcher)
                return dispatcher
            kernel = Kernel(fn, options)
            kernel.compile_seconds = compile_seconds
            _PENDING.setdefault(fn.__module__, []).append(kernel)
            return kernel

    if len(args) == 1 and callable(args[0]) and not options:
        return wrap(args[0])
    if args:
        raise TypeError("njit here takes options only (a signature compiles eagerly: use numba's)")
    return wrap


def load_numba() -> ModuleType:
    """numba, imported on the first call and set up to run kernels from its cache (see
    ``_set_up``); later kernels are numba's dispatchers at once."""
    global _numba, prange
    with _LOCK:
        if _numba is None:
            collecting = gc.isenabled()
            gc.disable()
            try:
                numba = _set_up()
            finally:
                if collecting:
                    gc.enable()
            # numba's objects (about 100,000) live as long as the process: left to the
            # collector, each full collection and the one at exit walked them all (0.1 to
            # 0.3 s of a one-shot match); frozen, they are never walked
            gc.freeze()
            _numba = numba
            prange = numba.prange
        return _numba


def _set_up() -> ModuleType:
    """Import numba, listen to its compiles and start its runtime (NRT), which the code of
    every kernel calls.

    numba refreshes its typing and target tables before each load from its cache: the first
    refresh of a process imports and installs every typing and lowering registry numba has,
    which only a compile uses: code read from the cache is machine code, and the modules its
    constants come from are imported as it is read (a tiny default match's main thread:
    0.68 s of CPU without the refresh, 0.71 s with it, least of 8 new processes). The
    kernels here load through ``LoadingCache``, which skips it; numba's compiler refreshes
    the tables itself before it compiles, so a kernel with no cache entry compiles as before.

    Of those modules, numba.np.arraymath (numba's NumPy functions, which most kernels'
    constants come from) checks that BLAS is there by importing scipy.linalg.cython_blas,
    and so all of scipy.linalg (0.15 to 0.3 s), for kernels that call np.dot and the like,
    which no built-in one does. The check only asks the import to succeed: arraymath is
    imported here while the module's name stands for an empty module when scipy is
    installed, taken away at once, so a kernel that does call BLAS imports the real one
    (numba does, when it compiles or first runs such a kernel)."""
    # OpenMP's threads (numba's parallel loops) wait for work asleep, not spinning: spun,
    # they kept a core busy between a match's parallel loops (16 % of a one-shot match's
    # CPU, 0.4 s), the core its serial parts, the scratch pool's thread and a host's other
    # processes need; a loop's start then waits for a wake-up (under 0.1 ms, where a loaded
    # host kept spinning threads waiting milliseconds). A caller's own setting wins.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import numba  # deferred: the point of this module (numba's import is a fixed cost)
    from numba.core import event  # deferred: numba's, imported just above
    from numba.core.registry import cpu_target  # deferred: numba's, imported just above
    from numba.core.runtime import rtsys  # deferred: numba's, imported just above
    notice = _CompileNotice()
    listener = type("CompileNotice", (event.Listener,), {
        "on_start": lambda self, e: notice.on_start(e),
        "on_end": lambda self, e: notice.on_end(e)})
    event.register("numba:compile", listener())
    stand_in = None
    if BLAS_MODULE not in sys.modules and importlib.util.find_spec("scipy") is not None:
        stand_in = sys.modules[BLAS_MODULE] = ModuleType(BLAS_MODULE)
    try:
        importlib.import_module("numba.np.arraymath")
    finally:
        if stand_in is not None and sys.modules.get(BLAS_MODULE) is stand_in:
            del sys.modules[BLAS_MODULE]
    rtsys.initialize(cpu_target.target_context)
    _untime_llvm_lock()
    global _cache_class
    _cache_class = _loading_cache(rtsys)
    _link_lazily(cpu_target.target_context.codegen())
    return numba


_cache_class = None       # the cache the kernels here load through, once numba is set up


def _untime_llvm_lock() -> None:
    """Take away numba's callbacks on llvmlite's lock, which broadcast two events at each
    call of an LLVM function (about 7,500 to load a default match's kernels from the cache;
    15 us a call with them, 8.7 without, on a loaded host) for one reader: the lock's time
    in a compile's statistics (``metadata["timers"]["llvm_lock"]`` of numba's compile
    results, 0 here)."""
    from llvmlite.binding import ffi  # deferred: numba's, imported by _set_up
    listed = getattr(getattr(ffi.lib, "_lock", None), "_cblist", None)
    for acquire, release in list(listed or ()):
        if getattr(acquire, "__module__", "").startswith("numba."):
            ffi.unregister_lock_callback(acquire, release)


def _loading_cache(rtsys):
    """numba's FunctionCache, loading an entry without refreshing the target's tables first
    (``_set_up``); numba's own class where it no longer has the methods this one calls."""
    from numba.core.caching import FunctionCache  # deferred: numba's, imported by _set_up
    if not all(hasattr(FunctionCache, m) for m in ("load_overload", "_load_overload",
                                                    "_guard_against_spurious_io_errors")):
        return FunctionCache

    class LoadingCache(FunctionCache):
        def load_overload(self, sig, target_context):
            rtsys.initialize(target_context)         # numba's refresh starts it: once
            with self._guard_against_spurious_io_errors():
                return self._load_overload(sig, target_context)

    return LoadingCache


def _link_lazily(codegen) -> None:
    """Have ``codegen`` read a cached kernel's symbols from its machine code, and parse the
    bitcode stored beside it only when a compile links against it.

    numba parses that bitcode on every load from its cache (an LLVM module for later
    compiles to link, and the list of symbols the code defines), about half of a load's
    time: 0.16 to 0.25 s of the 21 loads of a one-shot default match on a loaded host, 0.05
    to 0.10 s without. The symbols are the object file's own (``objsyms``: the same names
    as the bitcode's on every kernel of a default match); the module is parsed on first
    use. Object files other than ELF64, or a numba whose library class lacks what this
    calls, load as numba loads them."""
    base = getattr(codegen, "_library_class", None)
    engine = getattr(codegen, "_engine", None)
    needed = ("_unserialize", "enable_object_caching", "_set_compiled_object",
              "_finalize_final_module")
    if (base is None or not hasattr(codegen, "create_library")
            or not isinstance(getattr(engine, "_defined_symbols", None), set)
            or not all(hasattr(base, m) for m in needed)
            or isinstance(getattr(base, "_shared_module", None), property)):
        return
    import llvmlite.binding as ll  # deferred: numba's, imported by _set_up

    class LazyLinkingLibrary(base):
        @property
        def _shared_module(self):
            bitcode = self.__dict__.pop("_pending_bitcode", None)
            if bitcode is not None:
                self.__dict__["_parsed_shared_module"] = ll.parse_bitcode(bitcode)
            return self.__dict__.get("_parsed_shared_module")

        @_shared_module.setter
        def _shared_module(self, module):
            self.__dict__.pop("_pending_bitcode", None)
            self.__dict__["_parsed_shared_module"] = module

        @classmethod
        def _unserialize(cls, codegen, state):
            name, kind, data = state
            symbols = objsyms.defined_symbols(data[0]) if kind == "object" else None
            if symbols is None:
                return super()._unserialize(codegen, state)
            object_code, shared_bitcode = data
            library = codegen.create_library(name)
            library.enable_object_caching()
            library._set_compiled_object(object_code)
            library.__dict__["_pending_bitcode"] = shared_bitcode
            library._finalize_final_module()
            codegen._engine._defined_symbols |= symbols
            return library

    codegen._library_class = LazyLinkingLibrary


def _dispatcher(numba, fn, options: dict):
    """``numba.njit(**options)(fn)``, its cache (``cache=True``) a ``LoadingCache``."""
    if not options.get("cache") or _cache_class is None:
        return numba.njit(**options)(fn)
    dispatcher = numba.njit(**dict(options, cache=False))(fn)
    dispatcher._cache = _cache_class(fn)        # what numba's enable_caching sets, but ours
    return dispatcher


def bind(module_name: str) -> None:
    """Make the deferred kernels of ``module_name``, and of the modules they name, numba's."""
    with _LOCK:
        numba = load_numba()
        todo = [module_name]
        while todo:
            name = todo.pop()
            kernels = _PENDING.pop(name, None)
            module = sys.modules.get(name)
            if kernels is None or module is None:
                continue
            for kernel in kernels:
                kernel.dispatcher = _dispatcher(numba, kernel.py_func, kernel.options)
                _BOUND.append(kernel.dispatcher)
                _KERNELS[id(kernel.dispatcher)] = kernel
            space = module.__dict__
            for key, value in list(space.items()):
                if value is _PLACEHOLDER:
                    space[key] = numba.prange
                elif isinstance(value, Kernel):
                    if value.dispatcher is None:       # imported from a module not bound yet
                        bind(value.py_func.__module__)
                    space[key] = value.dispatcher
                elif isinstance(value, ModuleType) and value.__name__ in _PENDING:
                    todo.append(value.__name__)


class _CompileNotice:
    """A listener of numba's ``numba:compile`` event (a compile, not a load from the cache):
    the first compile of a process says so on stderr, once, and a kernel whose first
    compile takes LONG_COMPILE or more says so again with its estimate."""

    def __init__(self):
        self.said = False
        self.depth = 0                  # compiles nest: a kernel's callees compile inside

    def on_start(self, event):
        self.depth += 1
        kernel = _KERNELS.get(id(event.data["dispatcher"]))
        seconds = kernel.compile_seconds if kernel is not None else COMPILE_SECONDS
        if self.depth == 1 and (not self.said or seconds >= LONG_COMPILE):
            each = "" if seconds >= LONG_COMPILE else " each"
            print(f"fusionstereo: compiling kernels, once, about {seconds:.0f} s{each}; a first "
                  "match compiles about twenty, a minute or two (numba caches them for later "
                  "runs)", file=sys.stderr, flush=True)
            self.said = True

    def on_end(self, event):
        self.depth -= 1


def loaded_kernels() -> dict:
    """What this process has of its deferred kernels: ``dispatchers`` bound, ``loaded``
    (those holding compiled code), ``cache_loads`` (entries read from numba's cache) and
    ``compiled`` (compiled here, none in the cache)."""
    hits = misses = 0
    for d in _BOUND:
        stats = d.stats
        hits += sum(stats.cache_hits.values())
        misses += sum(stats.cache_misses.values())
    return {"dispatchers": len(_BOUND), "loaded": sum(bool(d.overloads) for d in _BOUND),
            "cache_loads": hits, "compiled": misses}
