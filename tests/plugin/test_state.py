"""One state per viewer (``ViewerState``, ``state_of``): what the plugin keeps about a viewer
lives there and nowhere else, and the console API reads it."""

import ast
import importlib
import pathlib

import dask.array as da
import numpy as np
import pytest
from _plugin_refs import SCALE, TRANSLATE, coons_sheet, make_volume

import napari_curved_sections.plugin as plugin
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin.flat.linked import view_of
from napari_curved_sections.plugin.state import state_of, states

#: the module-level registries ViewerState replaced (issue 21)
OLD_REGISTRIES = {
    "viewer_api": ("_MANAGERS", "_LINKS"),
    "viewer_api_flat": ("_CANVASES", "_CONTROLLERS"),
    "flat.controller": ("_VIEWS",),
    "cpr_link": ("_VIEWS",),
    "_qt.panel": ("_PANELS",),
    "_qt.vessel_widgets": ("_SECTIONS",),
    "volume": ("_CACHE",),
}


@pytest.mark.parametrize(("module", "names"), OLD_REGISTRIES.items())
def test_the_old_registries_are_gone(module, names):
    mod = importlib.import_module(f"napari_curved_sections.plugin.{module}")
    assert [n for n in names if hasattr(mod, n)] == []


def test_no_plugin_module_keeps_per_viewer_state_at_module_level():
    """Module-level WeakKeyDictionary / WeakValueDictionary: only state.py's one."""
    found = []
    for path in pathlib.Path(plugin.__file__).parent.rglob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Assign | ast.AnnAssign) and isinstance(
                getattr(node, "value", None), ast.Call
            ):
                text = ast.unparse(node.value)
                if "WeakKeyDictionary" in text or "WeakValueDictionary" in text:
                    found.append(path.name)
    assert found == ["state.py"]


def test_one_state_per_viewer_holds_curves_links_views_canvas(make_napari_viewer):
    v1, v2 = make_napari_viewer(show=True), make_napari_viewer(show=True)
    assert state_of(v1) is state_of(v1) and state_of(v1) is not state_of(v2)
    vol = v1.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name="vol")
    link = coons_sheet(v1, vol)
    s1 = state_of(v1)
    assert s1.curves is api.curve_manager(v1)
    assert list(s1.links.values()) == [link] == api.links(v1)
    assert api.links(v2) == [] and api.get_link(link.layer) is link
    ctl = fa.flatten_surface(v1, link.layer, method="parallel", pixel_size=2.0)
    assert s1.flat_views == [ctl] == fa.flat_views(v1)
    assert s1.canvas is fa.flat_canvas(v1) and state_of(v2).canvas is None
    assert s1 in states() and s1.views() == [ctl]
    # every layer of the view (and the surface it flattens) finds it
    for layer in [link.layer, *ctl.layers.values()]:
        assert view_of(layer) is ctl
    with pytest.raises(ValueError, match="not a layer of a live flat view"):
        view_of(vol)
    fa.close_flat_views(v1)
    assert s1.flat_views == [] and s1.canvas is None
    v1.layers.remove(link.layer)  # the link goes with its layer
    assert s1.links == {}
    with pytest.raises(ValueError, match="no live surface link"):
        api.get_link(link.layer)


def test_a_small_lazy_volume_is_read_once_per_viewer(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    arr = make_volume()
    layer = viewer.add_image(da.from_array(arr, chunks=10), scale=SCALE, name="lazy")
    state = state_of(viewer)
    a, b = state.volume_source(layer), state.volume_source(layer)
    assert isinstance(a.array, np.ndarray) and a.array is b.array  # one copy, shared
    np.testing.assert_array_equal(a.array, arr)
    layer.data = da.from_array(arr + 1, chunks=10)  # new data: a new copy
    c = state.volume_source(layer)
    assert c.array is not a.array
    np.testing.assert_array_equal(c.array, arr + 1)
