"""Distortion of a flat mesh (methods §4.4, thesis §5.4 and §6.4.1).

Per triangle, ``J`` (3×2) is the Jacobian of the affine map from the flat triangle to the
3D one; with singular values ``γ_max ≥ γ_min``, ``D = max(γ_max, 1/γ_min)`` (1 = isometric).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.polygons import points_in_polygon
from .flatmesh import FlatMesh


@dataclass(eq=False)
class Distortion:
    """Distortion of every face of a flat mesh.

    Attributes
    ----------
    per_face : ndarray, shape (F,)
        ``D`` per face; ``inf`` for a face with zero flat area (a collapsed or folded face).
    mean : float
        Mean of ``D`` weighted by 3D face area (over faces with finite D).
    max : float
        Largest finite ``D``.
    direction : ndarray, shape (F, 2)
        Unit vector in the flat plane along which the face is most distorted: the right
        singular vector of ``γ_min`` when ``γ_max < 1/γ_min`` (compression dominates),
        else that of ``γ_max``.
    gamma : ndarray, shape (F, 2)
        ``(γ_max, γ_min)`` per face.
    area_3d : ndarray, shape (F,)
        3D face areas used as weights.
    flat : FlatMesh
        The mesh measured.
    """

    per_face: np.ndarray
    mean: float
    max: float
    direction: np.ndarray
    gamma: np.ndarray
    area_3d: np.ndarray
    flat: FlatMesh

    @property
    def n_invalid(self) -> int:
        """Faces with infinite distortion (zero flat area)."""
        return int((~np.isfinite(self.per_face)).sum())

    def region(self, mask_or_polygon) -> float:
        """Area-weighted mean ``D`` over a sub-region of the faces.

        Parameters
        ----------
        mask_or_polygon : array_like
            Either a boolean mask ``(F,)`` over faces, or a closed polygon ``(m, 2)`` in
            flat ``xy``: faces whose flat centroid lies inside count.
        """
        sel = np.asarray(mask_or_polygon)
        if sel.dtype == bool:
            if sel.shape != self.per_face.shape:
                raise ValueError(f"face mask must have shape {self.per_face.shape}")
            mask = sel
        else:
            poly = np.asarray(sel, dtype=np.float64)
            if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
                raise ValueError("polygon must be (m, 2) flat coordinates with m >= 3")
            cent = self.flat.xy[self.flat.faces].mean(axis=1)
            mask = points_in_polygon(cent, poly)
        mask = mask & np.isfinite(self.per_face)
        w = self.area_3d[mask]
        if w.sum() <= 0:
            raise ValueError("the region contains no face of the flat mesh")
        return float((self.per_face[mask] * w).sum() / w.sum())


#: Faces measured at once: the temporaries of one block (~700 bytes a face) stay small, so
#: a mesh's distortion holds only its results (48 bytes a face) whatever its size.
_BLOCK = 1 << 16


def distortion(flat: FlatMesh) -> Distortion:
    """Per-face distortion of a flat mesh, its 3D-area-weighted mean, max and directions.

    ``mean`` and ``max`` are over the faces with a finite ``D``, so they are always finite;
    a mesh with no such face (no faces at all, or all collapsed) raises ``ValueError``
    saying it is degenerate. Faces are measured in blocks of 65 536: besides its results
    (``8 + 16 + 16 + 8`` bytes a face) the call holds a few MiB.
    """
    f = flat.faces
    n = len(f)
    per_face, area = np.empty(n), np.empty(n)
    direction, gamma = np.empty((n, 2)), np.empty((n, 2))
    for lo in range(0, n, _BLOCK):
        sl = slice(lo, lo + _BLOCK)
        per_face[sl], direction[sl], gamma[sl], area[sl] = _measure(flat, f[sl])
    fin = np.isfinite(per_face) & np.isfinite(area)
    w = area[fin]
    if not fin.any() or not w.sum() > 0:
        raise ValueError(
            f"the flat mesh is degenerate: {'it has no faces' if not len(f) else 'no face has'}"
            f"{'' if not len(f) else ' a finite distortion and a non-zero 3D area'} (e.g. "
            "crossing Coons curves or a surface collapsed to a line); check the curves"
        )
    mean = float((per_face[fin] * w).sum() / w.sum())
    mx = float(per_face[fin].max())
    return Distortion(
        per_face=per_face,
        mean=mean,
        max=mx,
        direction=direction,
        gamma=gamma,
        area_3d=area,
        flat=flat,
    )


def _measure(flat: FlatMesh, f: np.ndarray):
    """``(D, direction, (γ_max, γ_min), 3D area)`` of the faces ``f`` (F, 3)."""
    x0, x1, x2 = (flat.xy[f[:, i]] for i in range(3))
    p0, p1, p2 = (flat.xyz[f[:, i]] for i in range(3))
    e2 = np.stack([x1 - x0, x2 - x0], axis=-1)  # (F, 2, 2) columns = flat edges
    e3 = np.stack([p1 - p0, p2 - p0], axis=-1)  # (F, 3, 2)
    det = e2[:, 0, 0] * e2[:, 1, 1] - e2[:, 0, 1] * e2[:, 1, 0]
    ok = np.abs(det) > 1e-300
    inv = np.zeros_like(e2)
    safe = np.where(ok, det, 1.0)
    inv[:, 0, 0], inv[:, 1, 1] = e2[:, 1, 1] / safe, e2[:, 0, 0] / safe
    inv[:, 0, 1], inv[:, 1, 0] = -e2[:, 0, 1] / safe, -e2[:, 1, 0] / safe
    jac = e3 @ inv  # (F, 3, 2)
    g = np.swapaxes(jac, 1, 2) @ jac  # first fundamental form of the map (F, 2, 2)
    a, b, c = g[:, 0, 0], g[:, 0, 1], g[:, 1, 1]
    half_tr, root = 0.5 * (a + c), np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
    lam_max, lam_min = half_tr + root, np.maximum(half_tr - root, 0.0)
    g_max, g_min = np.sqrt(lam_max), np.sqrt(lam_min)
    with np.errstate(divide="ignore"):
        inv_min = np.where(g_min > 0, 1.0 / np.where(g_min > 0, g_min, 1.0), np.inf)
    per_face = np.where(ok, np.maximum(g_max, inv_min), np.inf)
    # eigenvector of g for lam_max is (b, lam_max - a) (or (lam_max - c, b)); min is ⟂
    v_max = np.stack([b, lam_max - a], axis=-1)
    alt = np.stack([lam_max - c, b], axis=-1)
    use_alt = np.linalg.norm(alt, axis=1) > np.linalg.norm(v_max, axis=1)
    v_max = np.where(use_alt[:, None], alt, v_max)
    n = np.linalg.norm(v_max, axis=1)
    v_max = np.where(n[:, None] > 1e-300, v_max / np.where(n > 0, n, 1.0)[:, None], [1.0, 0.0])
    v_min = np.stack([-v_max[:, 1], v_max[:, 0]], axis=-1)
    direction = np.where((g_max < inv_min)[:, None], v_min, v_max)
    area = 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
    return per_face, direction, np.stack([g_max, g_min], axis=-1), area


def distortion_map(image, face_distortion) -> np.ndarray:
    """Per-pixel distortion ``D`` ``(H, W)`` float64 from the pixel's flat triangle.

    Parameters
    ----------
    image : FlatImage
        Its ``face`` ``(H, W)`` gives each pixel's triangle (-1 off the mesh).
    face_distortion : Distortion or array_like (F,)
        ``distortion(flat)`` or its ``per_face``.

    Returns
    -------
    ndarray, shape (H, W)
        ``D`` (1 = isometric), NaN off the mesh and on faces whose ``D`` is undefined
        (degenerate). This is the one meaning of a distortion map: what is exported, and
        :attr:`FlatResult.distortion_map <napari_curved_sections.flatview.FlatResult>`.
        For display, :attr:`FlatResult.display_distortion` is NaN-free.
    """
    per_face = np.asarray(getattr(face_distortion, "per_face", face_distortion), np.float64)
    face = np.asarray(image.face)
    out = np.full(face.shape, np.nan)
    on = face >= 0
    if on.any() and face[on].max() >= len(per_face):
        raise ValueError("image.face indexes more faces than face_distortion has")
    out[on] = per_face[face[on]]
    return out
