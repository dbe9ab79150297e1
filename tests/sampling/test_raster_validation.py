"""rasterize and extract_texture validate what they index with (issue 16): bad face
indices, vertex arrays of another length, bad shapes, duck-typed flats."""

import numpy as np
import pytest

from napari_curved_sections import extract_texture
from napari_curved_sections.sampling import rasterize

# ---- rasterize ----------------------------------------------------------------------------
XY = [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]]


@pytest.mark.parametrize(
    "faces, match",
    [
        ([[0, 1, 10_000_000]], "index vertex 10000000, but there are 3 vertices"),
        ([[0, -1, 2]], "index vertex -1"),
        ([[0, 1]], r"shape \(F, 3\)"),
        ([[0.5, 1, 2]], "integer vertex indices"),
    ],
)
def test_rasterize_refuses_bad_face_indices(faces, match):
    with pytest.raises(ValueError, match=match):
        rasterize(XY, faces, 1.0)


def test_rasterize_refuses_vertex_arrays_of_another_length():
    with pytest.raises(ValueError, match=r"xyz must have shape \(3, 3\)"):
        rasterize(XY, [[0, 1, 2]], 1.0, xyz=np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"uv must have shape \(3, 2\)"):
        rasterize(XY, [[0, 1, 2]], 1.0, uv=np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"normals must have shape \(3, 3\)"):
        rasterize(XY, [[0, 1, 2]], 1.0, normals=np.zeros((2, 3)))


def test_rasterize_refuses_a_bad_shape_or_origin():
    with pytest.raises(ValueError, match="shape must be positive"):
        rasterize(XY, [[0, 1, 2]], 1.0, shape=(0, 4))
    with pytest.raises(ValueError, match="origin must be 2 finite numbers"):
        rasterize(XY, [[0, 1, 2]], 1.0, origin=[np.nan, 0.0])


def test_extract_texture_on_a_duck_flat_with_bad_faces_is_refused():
    from types import SimpleNamespace

    flat = SimpleNamespace(xy=np.array(XY), xyz=np.zeros((3, 3)), uv=None, faces=[[0, 1, 7]])
    with pytest.raises(ValueError, match="index vertex"):
        extract_texture(flat, np.zeros((4, 4, 4)), pixel_size=1.0)
