"""Marker curves and the surfaces built on them (no GUI imports).

Convention: every point is ``(..., 3)`` in napari world order ``(z, y, x)``, physical units.
"""

__all__: list[str] = []
