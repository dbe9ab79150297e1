"""Scanner geometry: RAS / LPS affines and napari's ``(z, y, x)`` world.

World coordinates of this package are millimetres in napari's ``(z, y, x)`` order, equal
to the patient/scanner RAS+ axes reversed: ``world = (S, A, R)``. A point's world
coordinates read backwards are the RAS point nibabel and 3D Slicer report; DICOM's LPS is
RAS with x and y negated.

An array laid out for napari is indexed ``(k, j, i)`` when the file indexes it
``(i, j, k)`` (NIfTI) — both the index and the world axes are reversed — so the napari
affine is the file's RAS affine with its first three rows and columns reversed:
``world = M @ (k, j, i, 1)`` with ``M = P @ A @ P`` and ``P`` the reversal of the first
three axes. No numpy array is copied for that: the data are transposed lazily.
"""

from __future__ import annotations

import numpy as np

__all__ = ["check_affine", "lps_to_ras", "ras_to_world_affine", "world_affine_summary"]

#: reversal of the first three homogeneous axes (its own inverse)
_REVERSE = np.eye(4)[[2, 1, 0, 3]]
#: LPS → RAS (x and y negated)
_LPS_TO_RAS = np.diag([-1.0, -1.0, 1.0, 1.0])


def ras_to_world_affine(ras_affine) -> np.ndarray:
    """The napari affine of a file's ``(i, j, k)`` → RAS affine once data are ``(k, j, i)``.

    Parameters
    ----------
    ras_affine : array-like, shape (4, 4)
        ``RAS = A @ (i, j, k, 1)`` (nibabel's ``img.affine``).

    Returns
    -------
    ndarray, shape (4, 4)
        ``(S, A, R, 1) = M @ (k, j, i, 1)``.
    """
    return _REVERSE @ np.asarray(ras_affine, dtype=np.float64) @ _REVERSE


def lps_to_ras(lps_affine) -> np.ndarray:
    """``(index) → LPS`` affine to ``(index) → RAS`` (rows x and y negated)."""
    return _LPS_TO_RAS @ np.asarray(lps_affine, dtype=np.float64)


def check_affine(affine, source: str) -> np.ndarray:
    """Return ``affine`` as a finite, invertible float64 (4, 4) homogeneous matrix, else raise.

    Raises
    ------
    ValueError
        Naming ``source``: wrong shape, NaN/inf, a last row other than ``[0, 0, 0, 1]``, or
        a linear part with (numerically) zero determinant.
    """
    m = np.asarray(affine, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"{source}: the affine must be 4 x 4, got shape {m.shape}")
    if not np.isfinite(m).all():
        raise ValueError(f"{source}: the affine contains NaN or inf; the header is corrupt")
    if not np.allclose(m[3], [0, 0, 0, 1]):
        raise ValueError(f"{source}: the affine's last row is {m[3].tolist()}, not [0, 0, 0, 1]")
    lin = m[:3, :3]
    scale = np.linalg.norm(lin, axis=0)
    if not (scale > 0).all() or abs(np.linalg.det(lin / scale)) < 1e-6:
        raise ValueError(
            f"{source}: the affine has zero determinant (voxel axes collapse: voxel sizes "
            f"{np.round(scale, 6).tolist()}); the header's geometry is broken — fix the "
            "sform/qform (or ImageOrientationPatient / PixelSpacing)"
        )
    return m


def world_affine_summary(affine) -> dict:
    """Voxel size (column norms) and whether the voxel axes are oblique, for metadata.

    ``oblique`` is False when every voxel axis runs along one world axis (possibly
    flipped), True for a rotated or sheared grid.
    """
    m = np.asarray(affine, dtype=np.float64)
    lin = m[:3, :3]
    voxel = np.linalg.norm(lin, axis=0)
    aligned = np.allclose(lin, np.diag(np.diag(lin)), rtol=0, atol=1e-9 * voxel.max())
    return {"voxel_size": voxel.tolist(), "oblique": not aligned}
