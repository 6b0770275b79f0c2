"""numba's on-disk cache, invalidated when any kernel source changes.

numba stamps a cached function with the hash of the one file that defines it.
The compiled loop (``pals_mj/sim/compiled.py``) inlines kernels from other
files (sensing, force elements, PMSM drive, drivers, the built-in laws) and
freezes module constants (the signal layout of ``conventions``), so an edit
to any of those left the loop's cache entry valid and stale: a run then used
the old code without a sign. This module gives every function of this package
the hash of all kernel sources as its stamp (:data:`KERNEL_SOURCES`), so one
edit recompiles all of them once.

It is installed from ``pals_mj/__init__.py``, before any kernel module is
imported (numba picks a function's cache locator when it is decorated).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import warnings
from functools import lru_cache

from numba.core import caching

__all__ = ["KERNEL_SOURCES", "kernel_source_files", "kernel_source_stamp", "package_roots",
           "install"]

#: Where the kernels and the constants they freeze live: (package, path inside it;
#: folders are taken whole). ``pals_mj.controllers`` and ``pals_mj.roads`` are folders
#: of their own in the source tree (pyproject's package-dir). tests/test_structure.py
#: checks that every module that uses numba is covered.
KERNEL_SOURCES = (("pals_mj", "conventions.py"), ("pals_mj", "interface.py"),
                  ("pals_mj", "sim"), ("pals_mj", "physics"), ("pals_mj", "actuator"),
                  ("pals_mj", "drivers"), ("pals_mj.roads", ""),
                  ("pals_mj.controllers", "runtime"))

_PACKAGES = ("pals_mj", "pals_mj.controllers", "pals_mj.roads")


@lru_cache(maxsize=1)
def package_roots() -> dict[str, str]:
    """Folder of each of this project's top packages (found, not imported)."""
    out = {"pals_mj": os.path.dirname(os.path.realpath(__file__))}
    for name in _PACKAGES[1:]:
        spec = importlib.util.find_spec(name)  # imports only the parent, pals_mj
        if spec is not None and spec.submodule_search_locations:
            out[name] = os.path.realpath(list(spec.submodule_search_locations)[0])
    return out


def kernel_source_files() -> list[str]:
    """The files whose content makes up :func:`kernel_source_stamp` (sorted)."""
    roots = package_roots()
    out = []
    for pkg, rel in KERNEL_SOURCES:
        path = os.path.join(roots[pkg], rel) if rel else roots[pkg]
        if os.path.isfile(path):
            out.append(path)
            continue
        for folder, dirs, files in os.walk(path, followlinks=True):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            out.extend(os.path.join(folder, f) for f in files if f.endswith(".py"))
    return sorted(out)


@lru_cache(maxsize=1)
def kernel_source_stamp() -> str:
    """sha256 over the kernel sources' paths (relative to their package) and contents.

    Independent of the layout: in the checkout the three packages are sibling folders,
    installed ``pals_mj.controllers`` and ``pals_mj.roads`` lie inside ``pals_mj``; each
    file is named by its innermost package and taken in (package, path) order, so a
    wheel's kernels carry the checkout's stamp (tools/check_wheel.sh reuses its cache).
    """
    roots = package_roots()
    named = []
    for path in kernel_source_files():
        pkg = max((p for p, r in roots.items() if _inside(path, r)), key=lambda p: len(roots[p]))
        named.append((pkg, os.path.relpath(path, roots[pkg]), path))
    h = hashlib.sha256()
    for pkg, rel, path in sorted(named):
        h.update(f"{pkg}:{rel}".encode())
        with open(path, "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def _inside(path: str, root: str) -> bool:
    try:
        return os.path.commonpath([os.path.realpath(path), root]) == root
    except ValueError:
        return False


def _ours(py_file: str) -> bool:
    return any(_inside(py_file, r) for r in package_roots().values())


def _with_project_stamp(base: type) -> type:
    class Locator(base):
        __doc__ = f"{base.__name__} for this package, stamped with every kernel source."

        def get_source_stamp(self):
            return kernel_source_stamp()

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _ours(py_file):
                return None
            return super().from_function(py_func, py_file)

    Locator.__name__ = Locator.__qualname__ = f"PalsMj{base.__name__}"
    return Locator


# numba's own order: a user-given NUMBA_CACHE_DIR, then __pycache__, then the user's
# cache folder.
_LOCATORS = tuple(_with_project_stamp(b) for b in (
    getattr(caching, name, None) for name in ("UserProvidedCacheLocator",
                                              "InTreeCacheLocator", "UserWideCacheLocator"))
    if b is not None)


def install() -> None:
    """Put this package's locators first in numba's list (idempotent). Where numba has
    no such list (a numba whose caching internals moved), warn and leave its own."""
    classes = getattr(getattr(caching, "CacheImpl", None), "_locator_classes", None)
    if not isinstance(classes, list):
        warnings.warn("pals_mj: this numba has no CacheImpl._locator_classes; kernel caches "
                      "keep numba's per-file stamps (clear __pycache__ after editing a "
                      "kernel)", RuntimeWarning, stacklevel=2)
        return
    for loc in reversed(_LOCATORS):
        if loc not in classes:
            classes.insert(0, loc)
