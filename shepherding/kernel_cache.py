"""numba's on-disk cache for the kernel, invalidated by a change to any file it compiles from.

numba stamps a cached function with a hash of its own source file only, and a cached
caller carries the compiled code of the functions it calls, with the values of the
globals it read. So an edit to kernel_grid.py, or to a constant the kernel reads from
algorithms.py or params.py, left kernel.py's compiled code in use, unchanged, until its
cache files were deleted: a changed model that silently ran the old one. Here every
function of those files (and of any file that calls :func:`install` with its own path,
such as a benchmark that inlines kernel functions) is stamped with a hash of all of
KERNEL_SOURCES instead, so a change to any of them recompiles what depends on it.
numba's locators are extended, not replaced (``NUMBA_CACHE_DIR`` still decides where the
cache lives); the list they live in, ``CacheImpl._locator_classes``, is numba's own.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
# kernel.py and every module of ours it imports, directly or not: the files whose code
# or module-level values its compiled functions may hold (tests/test_kernel_cache.py
# checks this list against the imports).
KERNEL_MODULES = (
    "kernel",
    "kernel_grid",
    "kernel_bearing",
    "kernel_cache",
    "kernel_work",
    "algorithms",
    "params",
    "choices",
    "placement",
    "results",
    "streams",
)
KERNEL_SOURCES = tuple(PACKAGE / f"{name}.py" for name in KERNEL_MODULES)
_stamped_files = set(KERNEL_SOURCES)


@functools.cache
def _digest(path: Path, mtime_ns: int, size: int) -> bytes:
    """sha256 of a file's bytes (memoised on its stat, as numba's own stamp is)."""
    return hashlib.sha256(path.read_bytes()).digest()


def source_stamp(py_file: Path) -> str:
    """The stamp of a stamped file's functions: a hash of KERNEL_SOURCES and the file."""
    combined = hashlib.sha256()
    for path in dict.fromkeys((*KERNEL_SOURCES, py_file)):
        stat = path.stat()
        combined.update(_digest(path, stat.st_mtime_ns, stat.st_size))
    return combined.hexdigest()


def _stamped(locator: type) -> type:
    """A subclass of one of numba's file-backed locators for the stamped files only."""

    class Stamped(locator):
        @classmethod
        def from_function(cls, py_func, py_file):
            if Path(py_file).resolve() not in _stamped_files:
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            return source_stamp(Path(self._py_file).resolve())

    Stamped.__name__ = Stamped.__qualname__ = f"Stamped{locator.__name__}"
    Stamped.stamps_kernel = True
    return Stamped


def kernel_jit(function=None, /, **options):
    """numba's njit as every kernel function is compiled (``@kernel_jit`` or
    ``@kernel_jit(inline="always")``): cached and stamped (:func:`install`), with NumPy's
    error model (no zero check before a quotient, so loops of quotients vectorise) and
    without numba's reference counting (``_nrt=False``). The kernel allocates nothing
    (NumPy allocates its scratch) and returns no array, so its callers hold every array
    it touches while it runs, and the counting only cost time: an atomic increment and
    decrement of each array a function is passed, takes from a tuple or views, 18-23 % of
    a step at N = 50, M = 10 (issue 16, session 11). numba refuses to compile, without
    it, a function that allocates an array or returns one it was not passed."""
    from numba import njit

    install()
    jit = njit(cache=True, error_model="numpy", _nrt=False, **options)
    return jit if function is None else jit(function)


def install(*also: str) -> None:
    """Stamp the kernel's functions (and those of the files ``also``) with KERNEL_SOURCES.
    Call it before the ``@njit(cache=True)`` decorators of those files run (:func:`kernel_jit`
    calls it). (numba is
    imported here, not with the module: a sweep's main process reads KERNEL_SOURCES
    without loading numba, a quarter of a second of its start.)"""
    from numba.core import caching

    _stamped_files.update(Path(name).resolve() for name in also)
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # numba >= 0.61 / before
    classes = impl._locator_classes
    if any(getattr(c, "stamps_kernel", False) for c in classes):
        return
    file_backed = [c for c in classes if issubclass(c, caching._SourceFileBackedLocatorMixin)]
    classes[:0] = [_stamped(c) for c in file_backed]
