"""Issue 16: the package imports without a writable cache (_numba_cache.py)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


PKG = SRC / "napari_curved_sections"


_SAMPLE = (
    "import os, numpy as np, napari_curved_sections as n\n"
    "v, m = n.sample(np.arange(8.0).reshape(2, 2, 2), [[0.5, 0.5, 0.5]])\n"
    "print(os.environ.get('NUMBA_CACHE_DIR'), v[0], m[0])\n"
)


def _unwritable_install(tmp_path) -> tuple[Path, Path]:
    """A copy of the package whose directories cannot hold a ``__pycache__`` (even for
    root: a regular file sits at that name), and a file to put unwritable paths under."""
    root = tmp_path / "site"
    shutil.copytree(PKG, root / PKG.name, ignore=shutil.ignore_patterns("__pycache__"))
    for d in [root / PKG.name, *(p for p in (root / PKG.name).rglob("*") if p.is_dir())]:
        (d / "__pycache__").write_text("")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    return root, blocker


def _env(root, blocker, **extra):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(
        PYTHONPATH=str(root),
        HOME=str(blocker / "home"),  # no writable home (nor ~/.cache)
        NUMBA_CACHE_DIR=str(blocker / "cache"),  # and the given cache dir is unwritable
        **extra,
    )
    return env


def test_import_works_with_no_writable_home_cache_dir_or_package(tmp_path):
    root, blocker = _unwritable_install(tmp_path)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.run(
        [sys.executable, "-c", _SAMPLE],
        env=_env(root, blocker, TMPDIR=str(tmp)),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    cache, value, inside = proc.stdout.split()
    assert Path(cache).parent == tmp and (float(value), inside) == (3.5, "True")
    assert any(Path(cache).rglob("*.nbi")), "kernels were cached in the fallback dir"
    assert (Path(cache).stat().st_mode & 0o777) == 0o700


def test_a_fallback_dir_owned_or_writable_by_others_is_not_used(tmp_path):
    root, blocker = _unwritable_install(tmp_path)
    tmp = tmp_path / "tmp"
    planted = tmp / f"napari-curved-sections-numba-{os.getuid()}"
    planted.mkdir(parents=True)
    planted.chmod(0o777)  # someone else could have put pickles here
    proc = subprocess.run(
        [sys.executable, "-c", _SAMPLE],
        env=_env(root, blocker, TMPDIR=str(tmp)),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    cache = Path(proc.stdout.split()[0])
    assert cache != planted and cache.parent == tmp
    assert not any(planted.iterdir())


def test_caching_is_switched_off_with_one_note_when_nothing_is_writable(tmp_path):
    root, blocker = _unwritable_install(tmp_path)
    script = (
        "import tempfile\n"
        f"tempfile.tempdir = {str(blocker / 'tmp')!r}\n"  # every temp dir unwritable too
        "import warnings; warnings.simplefilter('always')\n" + _SAMPLE
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        env=_env(root, blocker),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stderr.count("no writable directory for numba's cache") == 1
    assert proc.stdout.split()[1:] == ["3.5", "True"]
