"""numba's compiled-kernel cache goes to a per-user folder, never into the package (issue 13:
files that ``pip install .`` let numba write into site-packages survived ``pip uninstall`` as an
empty namespace package and broke the ``arlequin`` command)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

KERNEL = "from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n"


def _python(code: str, tmp_path, first: str = "import arlequin", **env) -> subprocess.CompletedProcess:
    """Run ``first`` then ``code`` in a fresh interpreter, with a kernel module in tmp_path/src."""
    src = tmp_path / "src"
    src.mkdir(exist_ok=True)
    (src / "kern.py").write_text(KERNEL)
    base = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "ARLEQUIN_CACHE_DIR")}
    base.update({"XDG_CACHE_HOME": str(tmp_path / "xdg"), "PYTHONPATH": os.pathsep.join([str(src), *sys.path])}, **env)
    return subprocess.run([sys.executable, "-c", f"{first}\n{code}"], env=base, capture_output=True, text=True,
                          timeout=300)


def _cache_files(folder):
    return sorted(p.name for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc"))


@pytest.mark.parametrize("first", ["import arlequin", "import numba.core.config, arlequin"],
                         ids=["arlequin_first", "numba_imported_before"])
def test_kernel_cache_goes_to_the_user_cache_folder_not_next_to_the_sources(tmp_path, first):
    res = _python("import os, kern\nassert kern.twice(2.0) == 4.0\nprint(os.environ['NUMBA_CACHE_DIR'])",
                  tmp_path, first=first)
    assert res.returncode == 0, res.stderr
    folder = tmp_path / "xdg" / "arlequin" / "numba"
    assert res.stdout.strip() == str(folder)
    assert _cache_files(folder), "no cache file written"
    assert _cache_files(tmp_path / "src") == []  # nothing beside the module


def test_a_cache_folder_the_user_chose_is_kept(tmp_path):
    mine = tmp_path / "mine"
    res = _python("import kern\nkern.twice(1.0)", tmp_path, NUMBA_CACHE_DIR=str(mine))
    assert res.returncode == 0, res.stderr
    assert _cache_files(mine) and not (tmp_path / "xdg" / "arlequin" / "numba").exists()


def test_arlequin_cache_dir_moves_the_numba_cache_with_the_calibration(tmp_path):
    res = _python("import os\nfrom arlequin.app import calibration\n"
                  "print(os.environ['NUMBA_CACHE_DIR']); print(calibration.cache_dir())",
                  tmp_path, ARLEQUIN_CACHE_DIR=str(tmp_path / "ac"))
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [str(tmp_path / "ac" / "numba"), str(tmp_path / "ac")]
