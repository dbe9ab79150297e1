"""The flat mesh: one structure every flattening method returns (methods §4).

Per vertex: the flat position ``xy`` (world units, axis order (row, col) = (y, x) of the
flat image), the 3D position ``xyz`` (napari world (z, y, x)) and the surface parameters
``uv``. Texture, distortion, picking, measurement and ROI all work on this one structure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_faces
from . import _locate

_ARRAYS = ("xy", "xyz", "uv", "faces")


@dataclass(eq=False)
class FlatMesh:
    """A triangulated surface with a flat (2D) embedding.

    Attributes
    ----------
    xy : ndarray, shape (V, 2)
        Flat positions, world units (isometric methods keep lengths).
    xyz : ndarray, shape (V, 3)
        3D world positions ``(z, y, x)``.
    uv : ndarray, shape (V, 2)
        Surface parameters of each vertex.
    faces : ndarray, shape (F, 3), int
        Triangles, indices into the vertex arrays.

        ``xy``, ``xyz``, ``uv`` and ``faces`` are read-only copies; assigning a new array
        re-validates it.
    method : str
        ``"ruled"``, ``"parallel"``, ``"radial"``, ``"bennis"``…
    focus : (float, float) or None
        Surface parameters ``(u, v)`` of the focus point.
    focus_xy : ndarray (2,) or None
        Flat position of the focus.
    normal : ndarray (3,) or None
        Plane normal ``N_p`` (parallel planes) or the focus normal (radial).
    lines : list of ndarray of int
        Lines of distance preservation, each an ordered vertex-index polyline; the
        UI draws them, measurement follows them.
    reference : ndarray of int or None
        Vertex-index polyline of the reference curve (parallel/Bennis).
    info : dict
        Method-specific extras (eigenvalues, steps, timings…).
    """

    xy: np.ndarray
    xyz: np.ndarray
    uv: np.ndarray
    faces: np.ndarray
    method: str = ""
    focus: tuple[float, float] | None = None
    focus_xy: np.ndarray | None = None
    normal: np.ndarray | None = None
    lines: list[np.ndarray] = field(default_factory=list)
    reference: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        self._validate()

    def __setattr__(self, name, value):
        # the kernels trust these arrays' shapes and indices: a replaced array is
        # validated (and frozen) again, and the point-location index rebuilt
        object.__setattr__(self, name, value)
        if name in _ARRAYS and "_index" in self.__dict__:
            self._validate()

    def _validate(self) -> None:
        """Convert, check and freeze ``xy``, ``xyz``, ``uv``, ``faces`` (read-only arrays).

        Frozen so that no in-place edit can put an out-of-range index under a kernel;
        build a new FlatMesh (``dataclasses.replace``) to change the geometry.
        """
        arrays = {k: self.__dict__[k] for k in _ARRAYS}
        for name in ("xy", "xyz", "uv"):
            if np.iscomplexobj(arrays[name]):
                raise ValueError(f"{name} must be real numbers, got a complex array")
            arrays[name] = np.array(arrays[name], dtype=np.float64, order="C")
        n = len(arrays["xy"])
        xy, xyz, uv = arrays["xy"], arrays["xyz"], arrays["uv"]
        if xy.shape != (n, 2) or xyz.shape != (n, 3) or uv.shape != (n, 2):
            raise ValueError(
                f"xy, xyz, uv must be (V, 2), (V, 3), (V, 2); got {xy.shape}, "
                f"{xyz.shape}, {uv.shape}"
            )
        arrays["faces"] = np.array(as_faces(arrays["faces"], n), order="C")
        for name in ("xy", "xyz", "uv"):
            if not np.isfinite(arrays[name]).all():
                raise ValueError(f"flattening produced non-finite {name}; this is a bug")
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "_index", None)

    # ---- geometry of the flat embedding ------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.xy)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(min_xy, max_xy)`` of the flat embedding."""
        return self.xy.min(axis=0), self.xy.max(axis=0)

    def signed_areas(self) -> np.ndarray:
        """Signed flat area of each face ``(F,)`` (positive = counter-clockwise)."""
        a, b, c = (self.xy[self.faces[:, i]] for i in range(3))
        return 0.5 * (
            (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        )

    def areas_3d(self) -> np.ndarray:
        """3D area of each face ``(F,)``, world units²."""
        a, b, c = (self.xyz[self.faces[:, i]] for i in range(3))
        return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)

    def flipped(self) -> np.ndarray:
        """Faces whose flat orientation opposes the mesh's dominant one, or degenerate.

        A flipped triangle means the surface folded over itself in the flat plane
        (too curved for the method): it must be flagged, not drawn as if valid.
        """
        s = self.signed_areas()
        dominant = 1.0 if (s > 0).sum() >= (s < 0).sum() else -1.0
        scale = max(float(np.ptp(self.xy, axis=0).max()), 1e-300) ** 2
        return s * dominant <= 1e-14 * scale

    # ---- point location -----------------------------------------------------------------
    def locate(self, points_xy) -> tuple[np.ndarray, np.ndarray]:
        """Find the face containing each flat point.

        Parameters
        ----------
        points_xy : array_like, shape (..., 2)

        Returns
        -------
        face : ndarray of int, shape (...)
            Face index, ``-1`` outside the flat mesh.
        bary : ndarray, shape (..., 3)
            Barycentric coordinates in that face (zeros outside).
        """
        pts = np.asarray(points_xy, dtype=np.float64)
        if pts.shape[-1:] != (2,):
            raise ValueError(f"points_xy must have shape (..., 2), got {pts.shape}")
        if not np.isfinite(pts).all():
            raise ValueError("points_xy contains NaN or inf")
        if self._index is None:
            self._index = _locate.FaceIndex(self.xy, self.faces)
        flat = pts.reshape(-1, 2)
        face, bary = self._index.query(flat)
        return face.reshape(pts.shape[:-1]), bary.reshape(pts.shape[:-1] + (3,))

    def interpolate(self, values, face, bary) -> np.ndarray:
        """Barycentric interpolation of per-vertex ``values`` (V, ...) at located points."""
        values = np.asarray(values)
        tri = self.faces[np.where(face >= 0, face, 0)]  # (..., 3)
        w = bary if values.ndim == 1 else bary[..., None]
        return (w * values[tri]).sum(axis=np.ndim(face))

    def to_world(self, points_xy) -> tuple[np.ndarray, np.ndarray]:
        """3D world positions ``(..., 3)`` of flat points and an inside mask ``(...)``."""
        face, bary = self.locate(points_xy)
        return self.interpolate(self.xyz, face, bary), face >= 0

    def to_uv(self, points_xy) -> tuple[np.ndarray, np.ndarray]:
        """Surface parameters ``(..., 2)`` of flat points and an inside mask ``(...)``."""
        face, bary = self.locate(points_xy)
        return self.interpolate(self.uv, face, bary), face >= 0
