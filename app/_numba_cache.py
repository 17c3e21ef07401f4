"""Give numba's ``cache=True`` a place to write when it has none.

numba 0.68 caches next to the sources (``__pycache__``) or, when that is not writable
(a non-editable install in a read-only site-packages), in the user cache dir
(~/.cache/numba). With neither (no writable home either) it raises "cannot cache
function ...: no locator available" while importing this package. Only then do we
point it at a private per-user folder in the temp dir: compiled code is loaded from
it, so it must not be writable by anyone else; otherwise a fresh one each run.
"""

from __future__ import annotations

import os
import tempfile


def _probe() -> None: ...


def ensure_cache_dir() -> None:
    try:
        from numba.core import caching, config
    except ImportError:  # numba moved its internals: keep its own behaviour
        return
    if getattr(config, "CACHE_DIR", ""):  # NUMBA_CACHE_DIR set by the user
        return
    source = os.path.join(os.path.dirname(__file__), "planning", "search.py")
    try:
        for locator in (caching.InTreeCacheLocator, caching.UserWideCacheLocator):
            if locator.from_function(_probe, source) is not None:
                return
    except AttributeError:
        return
    uid = getattr(os, "getuid", lambda: None)()
    path = os.path.join(tempfile.gettempdir(), f"narrowspace-numba-{uid}")
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.stat(path, follow_symlinks=False)
        private = (uid is None or st.st_uid == uid) and not st.st_mode & 0o022
    except OSError:
        private = False
    if not private:
        path = tempfile.mkdtemp(prefix="narrowspace-numba-")
    setattr(config, "CACHE_DIR", path)  # noqa: B010 - numba reads its config attributes dynamically
    os.environ["NUMBA_CACHE_DIR"] = path
