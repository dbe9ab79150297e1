"""flatten() never returns a flat mesh without faces (crossing Coons curves gave one)."""

import numpy as np
import pytest

import napari_curved_sections.flatten.dispatch as dispatch
from napari_curved_sections import CoonsSurface, FlatMesh, FlattenSpec, MarkerCurve, flatten


def test_a_flattening_without_faces_is_an_error(monkeypatch):
    b = MarkerCurve([[10, 5, 5], [12, 20, 8], [10, 33, 10.0]])
    c = MarkerCurve([[30, 5, 18], [32, 20, 20], [30, 33, 22.0]])
    empty = FlatMesh(np.zeros((3, 2)), np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((0, 3), int))
    monkeypatch.setattr(dispatch, "flatten_parallel", lambda *a, **k: empty)
    with pytest.raises(ValueError, match=r"flattening has no faces.*crossing Coons curves"):
        flatten(CoonsSurface([b, c]), FlattenSpec(method="parallel", normal=[1.0, 0.0, 0.0]))
