"""arlequin: explicit impact dynamics, FE and SPH zones glued by the Arlequin method."""

import os
import sys

__version__ = "0.1.0"

#: environment variable naming arlequin's per-user cache folder (calibration, numba cache)
CACHE_ENV = "ARLEQUIN_CACHE_DIR"


def user_cache_dir() -> str:
    """arlequin's per-user cache folder: ``$ARLEQUIN_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/arlequin``, else ``~/.cache/arlequin`` (the XDG base-directory rule)."""
    if os.environ.get(CACHE_ENV):
        return os.environ[CACHE_ENV]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "arlequin")


def _use_user_numba_cache() -> None:
    """Send numba's compiled-kernel cache to ``<user_cache_dir>/numba`` unless the user set
    ``NUMBA_CACHE_DIR``.

    By default numba writes its cache next to the sources, into ``arlequin/**/__pycache__``;
    in a non-editable install that is site-packages, and ``pip uninstall`` (which the README's
    second command runs) leaves those files behind as a folder that imports as an empty
    namespace package, breaking the ``arlequin`` command. Numba keys each cache entry on the
    source file's folder and content, so several installs share this folder safely. Where the
    folder cannot be created numba's own fallbacks apply (it skips a folder it cannot write).
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    path = os.path.join(user_cache_dir(), "numba")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return
    os.environ["NUMBA_CACHE_DIR"] = path  # inherited by the sweep's and calibration's processes
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba was imported first: read the variable now, not at the next compile
        config.reload_config()


_use_user_numba_cache()
