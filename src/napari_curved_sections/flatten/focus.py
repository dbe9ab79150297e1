"""The default focus of a flattening: the one place it is decided."""

from __future__ import annotations

import numpy as np

__all__ = ["default_focus"]


def default_focus(surface, focus=None, roi=None) -> tuple[float, float]:
    """The focus ``(u, v)`` a flattening uses.

    The area centroid of ``roi`` when given (clipped to the domain), else ``focus``, else
    the centre of the surface's parameter rectangle.

    Parameters
    ----------
    surface : Surface or SurfaceSamples
        Anything with ``u_range`` and ``v_range``.
    focus : (float, float), optional
    roi : array_like, shape (m, 2), optional
        Closed ``(u, v)`` polygon.

    Returns
    -------
    (float, float)

    Examples
    --------
    >>> import numpy as np
    >>> from napari_curved_sections import CoonsSurface
    >>> rows = [np.array([[z, 0.0, x] for x in (0.0, 10.0, 20.0)]) for z in (0.0, 5.0, 10.0)]
    >>> default_focus(CoonsSurface(rows))
    (0.5, 1.0)
    >>> u, v = default_focus(CoonsSurface(rows), roi=[(0, 0), (0.2, 0), (0.2, 0.3), (0, 0.3)])
    >>> round(u, 12), round(v, 12)
    (0.1, 0.15)
    """
    (u0, u1), (v0, v1) = surface.u_range, surface.v_range
    if roi is not None:
        from .optimal import polygon_centroid

        u, v = polygon_centroid(roi)
        return float(np.clip(u, u0, u1)), float(np.clip(v, v0, v1))
    if focus is not None:
        return float(focus[0]), float(focus[1])
    centre = getattr(surface, "data_centre", None)  # a surface with holes: on its data
    if callable(centre):
        return centre()
    return 0.5 * (u0 + u1), 0.5 * (v0 + v1)
