"""The sampling core never imports napari, Qt or magicgui."""

from __future__ import annotations

import subprocess
import sys


def test_no_gui_imports():
    code = (
        "import sys, napari_curved_sections.sampling as s\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('napari', 'qtpy', 'PyQt5', "
        "'PyQt6', 'PySide2', 'PySide6', 'magicgui', 'vispy')]\n"
        "print(','.join(bad))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == ""


def test_public_names_exported_at_top_level():
    import napari_curved_sections as top
    from napari_curved_sections import sampling

    # the top level is curated (issue 10): the everyday names, the rest by subpackage
    for name in (
        "sample",
        "extract_texture",
        "FlatImage",
        "surface_texture",
        "texture_from_atlas",
    ):
        assert getattr(top, name) is getattr(sampling, name)
