"""numba's on-disk cache, kept honest across modules.

numba keys a cached kernel on its own source file and bytecode only. A kernel
that calls the compiled functions of another module carries their machine
code in its own cache entry, so after that other module changes it would load
the stale copy (numba issue 6845). A cache entry also names the module its
kernel was compiled in, so a kernel cached under one import name (the
package's before a rename) fails to load under another. ``refresh`` flushes
a module's kernel caches when its import name or the sources it depends on
differ from those its cache was built with; every module with cached kernels
calls it once, at import, before any kernel runs.

It also chooses numba's threading layer for the kernels that share their work
among the cores (``parallel=True``): a fork-safe one (``workqueue``, or TBB if
installed), unless ``NUMBA_THREADING_LAYER`` says otherwise. GNU OpenMP, the
default where it is present, kills a process that forks after using it, and
the sweeps fork their workers after the parent has learned routes.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from types import ModuleType

import numba

__all__ = ["cold", "refresh"]

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "forksafe"


def refresh(module: str, namespace: dict, deps: list[ModuleType]) -> bool:
    """Flush the caches of ``module``'s kernels (the numba dispatchers in
    ``namespace`` defined there) if the sources of ``deps`` changed since
    they were cached, or ``module`` is not the import name they were cached
    under; True if it did."""
    kernels = [v for v in namespace.values()  # (a kernel without cache=True has a cache with no path)
               if getattr(getattr(v, "_cache", None), "cache_path", None) is not None
               and getattr(v, "__module__", None) == module]
    if not kernels:
        return False
    digest = hashlib.sha256(module.encode())
    for dep in sorted(deps, key=lambda m: m.__name__):
        digest.update(dep.__name__.encode())
        digest.update(Path(dep.__file__).read_bytes())
    stamp = Path(kernels[0]._cache.cache_path) / f"{module}.deps"
    try:
        if stamp.read_text() == digest.hexdigest():
            return False
    except OSError:
        pass
    for k in kernels:
        k._cache.flush()
    try:
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only cache: flushed again at the next import, which is safe
        pass
    return True


def cold(kernels: list) -> bool:
    """Whether any of these numba dispatchers (``cache=True``) has nothing
    usable in numba's on-disk cache: no index, or one its source has
    outdated. Then the next call compiles, which takes seconds; the command
    line says so before it starts. False where the cache cannot be read."""
    for k in kernels:
        cache = getattr(k, "_cache", None)
        try:
            if cache is not None and not cache._cache_file._load_index():  # numba's own staleness test
                return True
        except Exception:  # numba's internals moved: say nothing rather than fail
            return False
    return False
