from types import SimpleNamespace

import numpy as np
import pytest
from _vessel_refs import distance_to_curve, helix_curve, ramp


@pytest.fixture(scope="session")
def tube():
    """A tube of radius 3 mm about a helical axis (curvature 0.133/mm, torsion 0.067/mm)
    in anisotropic voxels (0.6, 0.4, 0.5) mm: labels (voxel centres within r), a smooth
    field (0.5 exactly at r, linear over 2 mm across it) and the exact distance."""
    scale = np.array([0.6, 0.4, 0.5])
    shape = (68, 70, 68)
    curve = helix_curve()
    d = distance_to_curve(curve, shape, scale)
    r = 3.0
    return SimpleNamespace(
        curve=curve,
        scale=scale,
        shape=shape,
        r=r,
        distance=d,
        labels=(d <= r).astype(np.uint8),
        field=ramp(d, r, 2.0),
        ramp_slope=0.5,
        # trilinear error of the field: |f''| (h_z² + h_y² + h_x²) / 8 with |f''| <=
        # slope / (d (1 − κ d)) ≈ 0.28/mm² near r, over the slope: a crossing moves by less
        # than 0.06 mm
        crossing_tol=0.06,
    )
