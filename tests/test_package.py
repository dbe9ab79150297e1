"""The package as users install it: imports, manifest, napari discovering the plugin."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import napari_curved_sections as ncs

GUI_MODULES = ("napari", "qtpy", "magicgui", "PyQt5", "PyQt6", "PySide2", "PySide6", "vispy")


def test_core_imports_without_gui():
    code = (
        "import sys, json, napari_curved_sections as m;"
        "[getattr(m, n) for n in m.__all__];"
        f"print(json.dumps([k for k in {GUI_MODULES!r} if k in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_public_api_is_documented():
    for name in ncs.__all__:
        obj = getattr(ncs, name)
        assert obj.__doc__ and len(obj.__doc__.strip()) > 20, name


def test_npe2_validate_with_imports():
    # the npe2 installed next to this interpreter, i.e. in the project's environment
    npe2 = Path(sys.executable).with_name("npe2")
    npe2 = str(npe2) if npe2.exists() else shutil.which("npe2")
    out = subprocess.run(
        [npe2, "validate", "--imports", "napari-curved-sections"], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_napari_viewer_loads_the_manifest(make_napari_viewer):
    import npe2

    viewer = make_napari_viewer()
    pm = npe2.PluginManager.instance()
    manifest = pm.get_manifest("napari-curved-sections")
    assert manifest.display_name == "Curved Sections"
    assert manifest.name in {m.name for m in pm.iter_manifests()}
    assert viewer.layers is not None


def test_test_module_basenames_are_unique():
    # pytest imports test modules by basename (rootdir mode): duplicates fail collection
    names = [p.name for p in Path(__file__).parent.rglob("test_*.py")]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)


def test_parallel_kernels_run_from_several_threads_at_once():
    """GUI workers call the kernels concurrently, and each kernel splits its own work over
    threads (no numba parfors: they compile 3-4 times slower, issue 23)."""
    from concurrent.futures import ThreadPoolExecutor

    from napari_curved_sections import _warmup, sample

    for name, disp in _warmup.kernels():
        assert not disp.targetoptions.get("parallel"), name
    rng = np.random.default_rng(1)
    vol = rng.random((40, 50, 60)).astype(np.float32)
    pts = rng.uniform(0, 39, size=(200_000, 3))
    expected, _ = sample(vol, pts)
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(lambda _: sample(vol, pts)[0], range(8)))
    for got in results:
        np.testing.assert_array_equal(got, expected)
