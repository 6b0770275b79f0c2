"""What produced a batch: the code version hashed into every run id, software versions,
the git revision."""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import platform
import subprocess
import sys
from importlib import resources
from pathlib import Path

__all__ = ["code_version", "software_versions", "git_revision"]

#: Packages whose files decide a run's result (hashed into the code version). The CLI,
#: the report and the viewers do not change a run and are left out.
_RESULT_PACKAGES = ("pals_mj", "pals_mj.controllers", "pals_mj.roads", "pals_mj.assets")
_EXCLUDED_ROOMS = ("cli", "report", "viz")
# Not .toml: a spec is no code (each run hashes its own configuration).
_SUFFIXES = (".py", ".json", ".xml", ".npz")


def _package_files():
    for pkg in _RESULT_PACKAGES:
        root = Path(str(resources.files(pkg)))
        for p in sorted(root.rglob("*")):
            rel = p.relative_to(root)
            if not p.is_file() or p.suffix not in _SUFFIXES or "__pycache__" in rel.parts:
                continue
            if pkg == "pals_mj" and rel.parts[0] in (*_EXCLUDED_ROOMS, "controllers", "roads",
                                                     "assets"):
                continue
            yield pkg, rel.as_posix(), p


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """SHA-256 (16 hex digits) over the files of the packages that decide a run's result.

    Any edit to the simulation, the controllers, their files or the metrics
    changes it (and so every run id); an edit to the CLI, report or viewers does not.
    """
    h = hashlib.sha256()
    for pkg, rel, p in _package_files():
        h.update(f"{pkg}/{rel}\0".encode())
        h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()[:16]


def software_versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in ("pals-mj", "mujoco", "numpy", "scipy", "control", "slycot", "numba", "dask",
                 "distributed", "pyarrow"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_revision() -> dict:
    """The checkout's git revision and whether its tracked files differ from it."""
    root = Path(__file__).resolve().parents[2]

    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              timeout=10)

    try:
        rev = git("rev-parse", "HEAD")
        if rev.returncode != 0:
            return {"revision": None}
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip() != ""
        return {"revision": rev.stdout.strip(), "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"revision": None}
