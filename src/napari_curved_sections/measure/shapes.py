"""napari shapes as flat polylines and polygons (what a measurement or ROI is drawn as)."""

from __future__ import annotations

import numpy as np

__all__ = ["shape_polygon"]

# vertices of an ellipse's polygon
_ELLIPSE_POINTS = 360


def shape_polygon(shape_type: str, vertices) -> tuple[np.ndarray, bool]:
    """Vertices of a napari shape as a flat polyline/polygon.

    Parameters
    ----------
    shape_type : {"line", "path", "polygon", "rectangle", "ellipse"}
    vertices : ndarray (m, 2)
        The shape's data (an ellipse: the 4 corners of its bounding box).

    Returns
    -------
    points : ndarray (k, 2)
    closed : bool
    """
    v = np.asarray(vertices, dtype=float)[:, -2:]
    if shape_type == "ellipse":
        c = v.mean(axis=0)
        a, b = (v[1] - v[0]) / 2.0, (v[3] - v[0]) / 2.0
        t = np.linspace(0.0, 2 * np.pi, _ELLIPSE_POINTS, endpoint=False)[:, None]
        return c + np.cos(t) * a + np.sin(t) * b, True
    return v, shape_type in ("polygon", "rectangle")
