"""One switch for the numba-compiled hot kernels.

A kernel is a plain Python function on floats and float64 arrays, written once; ``kernel``
compiles it with numba (``cache=True``: compiled once per machine, then loaded from
__pycache__). QUAD_SITL_NO_JIT=1, or numba failing to import, leaves every kernel as the
plain Python function, so the same source runs either way (slower without numba).
Compiled kernels use no fastmath: IEEE arithmetic in source order, as CPython does.

numba's cache notices edits to a kernel's own file only, not to kernels it calls from other
files (an effect's formula compiled into the plant kernel, a helper shared by two kernels).
So the source files of all kernels are stamped in ``__pycache__/kernel_sources.json``; when
any of them changed since, every cached kernel of the package is dropped and recompiled.

``mark_cache_complete`` (called after a warm-up flight compiled every per-tick kernel) records
those stamps, the cache's index files, the numba build and each kernel's signatures in
``__pycache__/kernel_cache_complete.pkl`` (dropped with the caches, and when a kernel file new
to the cache is imported). ``cache_complete()`` is then true until any of them changes, and
``load_cached()`` loads those signatures from the cache without flying anything.

numba itself is imported at the first kernel, not with this module, so a first run checks the
cache without it and compiles in child processes (quad_sitl.warm_up): what LLVM keeps of each
compile is never given back, so a child compiles within a memory limit (``CompileLimit``) and
hands the rest on to the next.
"""

from __future__ import annotations

import importlib.util
import json
import os
import pickle
import sys
import time
from pathlib import Path

# numba (and LLVM with it: 65 MB of RSS) is imported at the first kernel, not with this module
_NUMBA_SPEC = None if os.environ.get("QUAD_SITL_NO_JIT") else importlib.util.find_spec("numba")
WANTED = _NUMBA_SPEC is not None
numba = None
_numba_tried = False


def _numba():
    """numba, imported once; None with QUAD_SITL_NO_JIT or when it fails to import."""
    global numba, _numba_tried
    if WANTED and not _numba_tried:
        _numba_tried = True
        try:
            import numba as imported
        except ImportError:  # pragma: no cover - a broken install runs the plain kernels
            imported = None
        numba = imported
    return numba


def available() -> bool:
    return _numba() is not None


def new_state(n: int):
    """A zeroed kernel state of n floats: a float64 array for the compiled kernels, a list of
    Python floats without numba (so the plain kernels compute with floats, not numpy scalars)."""
    if _numba() is None:
        return [0.0] * n
    import numpy as np
    return np.zeros(n)


KERNELS: list = []        # every compiled kernel's dispatcher (warm-up coverage is tested)
PACKAGE_DIR = Path(__file__).resolve().parent
STAMP_FILE = PACKAGE_DIR / "__pycache__" / "kernel_sources.json"


def _stamp(path: str) -> list:
    st = os.stat(path)
    return [st.st_mtime_ns, st.st_size]


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(exist_ok=True)
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError:       # a read-only install: numba caches elsewhere and nobody edits it
        tmp.unlink(missing_ok=True)


def _complete_file() -> Path:
    return STAMP_FILE.with_name("kernel_cache_complete.pkl")


def _forget_complete() -> None:
    try:
        _complete_file().unlink(missing_ok=True)
    except OSError:
        pass


def _read_stamps() -> dict | None:
    try:
        stamps = json.loads(STAMP_FILE.read_text())
    except (OSError, ValueError):
        return None
    return stamps if isinstance(stamps, dict) else None


def _write_stamps(stamps: dict) -> None:
    _write_atomic(STAMP_FILE, json.dumps(stamps, sort_keys=True).encode())


def _cache_index_files() -> list[str]:
    return sorted(str(f) for f in PACKAGE_DIR.rglob("__pycache__/*.nbi"))


def _numba_version() -> str | None:
    """numba's version without importing it: the name of its dist-info directory beside the
    package (importlib.metadata costs 60 ms of a warm start-up here), else its metadata."""
    if not WANTED:
        return None
    beside = Path(_NUMBA_SPEC.origin).parent.parent
    for info in beside.glob("numba-*.dist-info"):
        return info.name[len("numba-"):-len(".dist-info")]
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("numba")
    except PackageNotFoundError:
        return None


def _build() -> dict:
    """What a cached kernel was compiled for: another numba, Python or cache dir recompiles."""
    return {"numba": _numba_version(), "python": sys.version, "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR", "")}


def _name(dispatcher) -> str:
    return f"{dispatcher.py_func.__module__}:{dispatcher.py_func.__qualname__}"


def signatures_so_far() -> dict:
    """Per kernel name, the signatures this process compiled or loaded."""
    return {_name(k): list(k.signatures) for k in KERNELS if k.signatures}


def mark_cache_complete(signatures: dict | None = None) -> None:
    """Record that every kernel compiled so far (or ``signatures``, from compile children) is in
    the cache, with its signatures (after a warm-up flight). The numba types pickle as numba's own
    cache index does, apart from the rest, so checking the record imports no numba."""
    signatures = signatures_so_far() if signatures is None else signatures
    record = {"build": _build(), "stamps": _read_stamps() or {}, "index_files": _cache_index_files(),
              "kernels": sorted(signatures), "signatures": pickle.dumps(signatures)}
    _write_atomic(_complete_file(), pickle.dumps(record))


def _complete_record() -> dict | None:
    """The record of the last complete warm-up if every kernel it compiled is still cached:
    same numba build, every kernel source unchanged, every cache index file present."""
    try:
        record = pickle.loads(_complete_file().read_bytes())
    except Exception:     # missing, torn or from another numba: not complete
        return None
    if not isinstance(record, dict) or record.get("build") != _build() or not record.get("stamps"):
        return None
    try:
        if any(_stamp(path) != stamp for path, stamp in record["stamps"].items()):
            return None
    except (OSError, TypeError, AttributeError):
        return None
    if not all(os.path.exists(f) for f in record.get("index_files", ())):
        return None
    return record


def cache_complete() -> bool:
    return not WANTED or _complete_record() is not None


def cached_signatures() -> dict:
    """Per kernel name, the signatures the complete cache holds (numba types: imports numba)."""
    record = _complete_record()
    if record is None or _numba() is None:
        return {}
    try:
        return pickle.loads(record["signatures"])
    except Exception:     # torn or from another numba: nothing recorded
        return {}


# numba sets up its compiler context at the first load or compile of any kernel, importing all
# its implementation registries; the one of np.correlate / np.convolve imports scipy.linalg
# (0.15-0.2 CPU s here, a sixth of a warm start-up) only to see whether those may call BLAS.
# No kernel calls them, so the context is set up with that module hidden (np.dot, should a
# kernel ever use it, still imports scipy when it is compiled).
BLAS_PROBE = "scipy.linalg.cython_blas"


_compiler_ready = False


def compiler_set_up() -> bool:
    """Whether this process set up numba's compiler (a compile, or a cache load that failed)."""
    return _compiler_ready


def set_up_compiler() -> None:
    """numba's compiler context, without scipy.linalg unless something imported it already.
    Once per process: every kernel's first call from Python runs it."""
    global _compiler_ready
    if _numba() is None or _compiler_ready:
        return
    _compiler_ready = True
    from numba.core.registry import cpu_target

    hide = BLAS_PROBE not in sys.modules
    if hide:
        sys.modules[BLAS_PROBE] = None       # import raises ImportError: numba's probe says no BLAS
    try:
        cpu_target.target_context.refresh()
    finally:
        if hide and sys.modules.get(BLAS_PROBE, False) is None:
            del sys.modules[BLAS_PROBE]


def cached_kernel_modules() -> list[str]:
    """The modules whose kernels the complete cache holds (import them before load_cached)."""
    record = _complete_record() or {}
    return sorted({name.split(":")[0] for name in record.get("kernels", ())})


def load_cached() -> int:
    """Load every signature the complete cache records for the kernels defined so far: a
    cache hit each (no compile) instead of a load at the kernel's first call. How many."""
    signatures = cached_signatures()
    n = 0
    for k in KERNELS:
        for sig in signatures.get(_name(k), ()):
            if sig not in k.signatures:
                k.compile(sig)
                n += 1
    return n


def cache_writable() -> bool:
    """Whether this process can record the cache (not a read-only install)."""
    return os.access(STAMP_FILE.parent if STAMP_FILE.parent.exists() else PACKAGE_DIR, os.W_OK)


class CompileLock:
    """One process at a time compiles the package's kernels (an flock on __pycache__/
    kernel_compile.lock, released if its holder dies): a second first run waits, then finds the
    cache complete. Where it cannot lock (no fcntl, a read-only tree) it does not wait."""

    def __enter__(self):
        self._file = None
        try:
            import fcntl
            STAMP_FILE.parent.mkdir(exist_ok=True)
            self._file = open(STAMP_FILE.with_name("kernel_compile.lock"), "a")
            fcntl.flock(self._file, fcntl.LOCK_EX)
        except (ImportError, OSError):
            pass
        return self

    def __exit__(self, *exc):
        if self._file is not None:
            self._file.close()          # releases the lock


def drop_cached_kernels() -> int:
    """Delete every numba cache file of the package; returns how many."""
    n = 0
    for f in PACKAGE_DIR.rglob("__pycache__/*.nb[ic]"):
        try:
            f.unlink()
            n += 1
        except OSError:
            pass
    return n


def _check_stamps() -> dict:
    """The recorded stamps if every kernel source is unchanged; else drop the caches and start over."""
    stamps = _read_stamps()
    if stamps is not None:
        try:
            if all(_stamp(path) == stamp for path, stamp in stamps.items()):
                return stamps
        except OSError:
            pass
    drop_cached_kernels()
    _forget_complete()
    _write_stamps({})
    return {}


_stamps = _check_stamps() if WANTED else {}


def _stamp_source(fn) -> None:
    path = fn.__code__.co_filename
    stamp = _stamp(path)
    if _stamps.get(path) == stamp:
        return
    fresh = _read_stamps() or {}             # other processes (compile children) may have added files meanwhile
    if fresh.get(path) != stamp:             # a kernel file new to the cache: not complete any more
        _forget_complete()
        fresh.update(_stamps)
        fresh[path] = stamp
        _write_stamps(fresh)
    _stamps.update(fresh)


def helper(fn):
    """``fn`` itself, which kernels may call as well (numba's register_jitable): a plain
    function for Python callers (floats or arrays), compiled into each kernel that calls it.
    Its file is stamped as a kernel's is, so an edit to it rebuilds those kernels."""
    if _numba() is None:
        return fn
    _stamp_source(fn)
    from numba.extending import register_jitable
    return register_jitable(cache=True)(fn)


_dispatcher_class = None
_first_calls_s = [0.0]       # wall seconds kernels' first calls spent loading or compiling


def rss_mb() -> float | None:
    """This process's resident set now (Linux /proc; None elsewhere)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


class CompileLimit:
    """A compile child's memory limit (quad_sitl.warm_up). A compile adds to the process what LLVM
    keeps of it (up to ~27 MB for the plant kernel here) and none of it is given back, so a compile
    starts only while the RSS plus the largest addition seen so far stays within ``limit_mb``;
    otherwise the kernel is left to the next child (``deferred``) and this call runs the plain
    function, as does every kernel call inside it. The first compile of a child always starts."""

    FIRST_GUESS_MB = 30.0       # the largest kernel's addition, until one is measured

    def __init__(self, limit_mb: float):
        self.limit_mb = limit_mb
        self.largest_mb = self.FIRST_GUESS_MB
        self.started = 0
        self.deferred: dict[str, list] = {}
        self.plain_depth = 0

    def room(self) -> bool:
        rss = rss_mb()
        return self.started == 0 or rss is None or rss + self.largest_mb <= self.limit_mb

    def defer(self, dispatcher, sig) -> None:
        sigs = self.deferred.setdefault(_name(dispatcher), [])
        if sig not in sigs:
            sigs.append(sig)

    def run(self, compile_fn):
        """compile_fn(), measuring what it added."""
        self.started += 1
        before = rss_mb()
        try:
            return compile_fn()
        finally:
            after = rss_mb()
            if before is not None and after is not None:
                self.largest_mb = max(self.largest_mb, after - before)


_limit: CompileLimit | None = None


def limit_compiles(limit_mb: float) -> CompileLimit:
    """From now on, compile only within ``limit_mb`` of RSS (a compile child)."""
    global _limit
    _limit = CompileLimit(limit_mb)
    return _limit


def compile_within_limit(dispatcher, sig) -> bool:
    """Compile (or load) one signature if the limit leaves room; else defer it. Whether it ran."""
    if _limit is not None and not _limit.room():
        _limit.defer(dispatcher, sig)
        return False
    if _limit is None:
        dispatcher.compile(sig)
    else:
        _limit.run(lambda: dispatcher.compile(sig))
    return True


def kernel_named(name: str):
    """The dispatcher of ``module:qualname`` (importing its module), or None."""
    import importlib

    importlib.import_module(name.split(":")[0])
    return next((k for k in KERNELS if _name(k) == name), None)


def compiled_so_far() -> tuple[int, float]:
    """How many kernel signatures this process compiled (cache misses; loads from the cache
    are not counted), and the wall seconds that first calls spent loading or compiling."""
    n = sum(sum(k.stats.cache_misses.values()) for k in KERNELS)
    return n, _first_calls_s[0]



def _kernel_dispatcher_class():
    """numba's CPU dispatcher, except that a call from another kernel is typed without literal
    arguments: numba types a constant (a state offset, a filter index) as ``Literal[int](45)``
    and compiles the callee once per constant value, each compile as long as the int64 one
    that serves them all."""
    global _dispatcher_class
    if _dispatcher_class is None:
        from numba.core import types
        from numba.core.caching import FunctionCache
        from numba.core.registry import CPUDispatcher
        from numba.core.runtime import rtsys

        class KernelCache(FunctionCache):
            def load_overload(self, sig, target_context):
                """A cached kernel needs numba's runtime, not its compiler: numba's own load first
                sets up the whole compiler context (imports and installs every implementation
                registry, a fifth of a warm start-up), which only a compile needs."""
                if not _compiler_ready:
                    rtsys.initialize(target_context)
                    try:
                        cres = self._load_overload(sig, target_context)
                    except Exception:         # a symbol only the full context provides: load as numba does
                        cres = None
                    if cres is not None:
                        return cres
                    set_up_compiler()         # a compile follows, or numba's own load
                return super().load_overload(sig, target_context)

        class KernelDispatcher(CPUDispatcher):
            def enable_caching(self):
                self._cache = KernelCache(self.py_func)

            def _compile_for_args(self, *args, **kws):
                """A call from Python with new argument types: load or compile that signature
                (in a compile child over its limit: run the plain function, compile it later)."""
                if _limit is not None and not kws:
                    if _limit.plain_depth == 0 and _limit.room():
                        return _limit.run(lambda: self._timed_compile_for_args(*args))
                    if _limit.plain_depth == 0:
                        _limit.defer(self, tuple(self.typeof_pyval(a) for a in args))
                    return self._plain_call
                return self._timed_compile_for_args(*args, **kws)

            def _timed_compile_for_args(self, *args, **kws):
                t0 = time.perf_counter()
                try:
                    return super()._compile_for_args(*args, **kws)
                finally:
                    _first_calls_s[0] += time.perf_counter() - t0

            def _plain_call(self, *args):
                """The plain function, and every kernel it calls too (a deferred compile)."""
                _limit.plain_depth += 1
                try:
                    return self.py_func(*args)
                finally:
                    _limit.plain_depth -= 1

            def get_call_template(self, args, kws):
                return super().get_call_template(tuple(types.unliteral(a) for a in args),
                                                 {k: types.unliteral(v) for k, v in kws.items()})

        _dispatcher_class = KernelDispatcher
    return _dispatcher_class


def kernel(fn):
    """``fn`` compiled with numba (nopython, cached), or ``fn`` itself without numba. A function
    made a kernel twice (two modules calling one helper) is one dispatcher, compiled once."""
    if _numba() is None:
        return fn
    for known in KERNELS:
        if known.py_func is fn:
            return known
    _stamp_source(fn)
    dispatcher = _kernel_dispatcher_class()(py_func=fn, locals={}, targetoptions={"nopython": True})
    dispatcher.enable_caching()
    KERNELS.append(dispatcher)
    return dispatcher
