"""Where numba keeps the compiled kernels, and the one-line notice of a cold compile.

The cache directory is chosen before numba is imported, in this order:

1. ``NUMBA_CACHE_DIR`` when the user has set it;
2. this package's ``__pycache__`` when it is writable (a source checkout, a user
   install): numba's own in-tree default;
3. a user cache directory, ``$XDG_CACHE_HOME/newtonapf/numba`` (``~/.cache/...``);
4. a per-user directory under the system temporary directory.

A read-only install therefore still caches (3 or 4), and if no directory at all is
writable the kernels are compiled in memory for each process. numba writes every cache
file to a temporary name and renames it into place, so several processes compiling
at once with a cold cache each end with a complete, loadable cache.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

_PACKAGE_CACHE = Path(__file__).resolve().parent / "__pycache__"


def _writable(path: Path) -> bool:
    """Whether ``path`` exists (or can be created) and files can be written in it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def choose_cache_dir() -> Path | None:
    """The directory numba caches in, or None for numba's in-tree default.

    Returns None when ``NUMBA_CACHE_DIR`` is set (numba uses it) or when the package's
    own ``__pycache__`` is writable; otherwise the first writable fallback.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    if _writable(_PACKAGE_CACHE):
        return None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    user = Path(base) / "newtonapf" / "numba"
    if _writable(user):
        return user
    uid = os.getuid() if hasattr(os, "getuid") else 0
    tmp = Path(tempfile.gettempdir()) / f"newtonapf-numba-{uid}"
    return tmp if _writable(tmp) else None


def configure() -> None:
    """Point numba at a writable cache directory; call before the kernels are defined."""
    chosen = choose_cache_dir()
    if chosen is None:
        return
    os.environ["NUMBA_CACHE_DIR"] = str(chosen)
    numba_config = sys.modules.get("numba.core.config")
    if numba_config is not None:
        # numba was imported before us: it read its configuration already.
        numba_config.CACHE_DIR = str(chosen)


def cache_location() -> str:
    """Human-readable cache directory, for the notice."""
    return os.environ.get("NUMBA_CACHE_DIR") or str(_PACKAGE_CACHE)


def is_cached(dispatcher: object) -> bool:
    """Whether a cached njit function has fresh machine code on disk (compiled before).

    Fresh: numba's index file exists, was written by this numba version and for this
    source; an index left by an older source (an upgrade, an edit) is stale, and numba
    compiles again. Uses numba's cache object; any surprise in its layout counts as
    cached, so the worst case is a missing notice, never a spurious one.
    """
    try:
        load_index = dispatcher._cache._cache_file._load_index  # type: ignore[attr-defined]
    except AttributeError:
        return True
    try:
        return bool(load_index())
    except Exception:  # noqa: BLE001 - an unreadable index: numba recompiles, say so
        return False


_announced: set[str] = set()


def announce_compile(family: str) -> None:
    """Print, once per process and kernel family, that the family is being compiled.

    Args:
        family: What is compiled, e.g. ``"planar"``, ``"spatial"``: each family is
            compiled the first time a problem needs it, once for the install.
    """
    if family in _announced:
        return
    _announced.add(family)
    print(
        f"newtonapf: compiling the {family} kernels, once for this install (a minute or "
        f"more, several on a busy machine; each kind of robot compiles its own on first "
        f"use); later runs load them from {cache_location()}",
        file=sys.stderr,
        flush=True,
    )
