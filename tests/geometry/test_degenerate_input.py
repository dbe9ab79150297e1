"""Degenerate curves and surfaces: our message, never a raw numpy or linalg error."""

import re

import numpy as np
import pytest

from napari_curved_sections import (
    CoonsSurface,
    MarkerCurve,
    RuledSurface,
    distortion,
    flatten_parallel,
)


# ---- degenerate geometry and messages -----------------------------------------------------
def test_complex_control_points_are_refused():
    with pytest.raises(ValueError, match="must be real coordinates; got complex"):
        MarkerCurve(np.array([[0, 0, 0], [1, 1j, 0]]))


def test_points_at_1e200_get_our_message():
    with pytest.raises(ValueError, match=r"coordinate of 1e\+200.*check the units"):
        MarkerCurve([[0, 0, 0], [1e200, 0, 0]])


@pytest.mark.parametrize("width", [1e300, 1e-300])
def test_degenerate_ruled_width_is_refused(width):
    curve = MarkerCurve([[10, 10, 5], [20, 22, 12], [30, 15, 20.0]])
    with pytest.raises(ValueError, match=re.escape(f"width={width:g} is degenerate")):
        RuledSurface(curve, width)


def test_collinear_coons_is_a_clear_message_not_linalgerror():
    line = CoonsSurface(
        [MarkerCurve([[0, 0, 0], [0, 0, 1.0]]), MarkerCurve([[0, 0, 3], [0, 0, 4.0]])]
    )
    with pytest.raises(ValueError, match="the surface is degenerate"):
        flatten_parallel(line, (0.5, 0.5))


def test_a_huge_plane_normal_is_normalized_without_overflow():
    b = MarkerCurve([[10, 5, 5], [12, 20, 8], [10, 33, 10.0]])
    c = MarkerCurve([[30, 5, 18], [32, 20, 20], [30, 33, 22.0]])
    surf = CoonsSurface([b, c])
    big = flatten_parallel(surf, (0.5, 0.5), normal=(1e308, 1e308, 0.0))
    unit = flatten_parallel(surf, (0.5, 0.5), normal=(1.0, 1.0, 0.0))
    np.testing.assert_allclose(big.normal, unit.normal)


def test_distortion_of_a_mesh_without_faces_is_an_error_not_inf():
    from napari_curved_sections import FlatMesh

    empty = FlatMesh(np.zeros((3, 2)), np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((0, 3), int))
    with pytest.raises(ValueError, match="degenerate: it has no faces"):
        distortion(empty)
    collapsed = FlatMesh([[0, 0], [1, 0], [2, 0]], np.zeros((3, 3)), np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="no face has a finite distortion"):
        distortion(collapsed)
