"""World → voxel conversion with napari layer semantics, and argument validators.

napari maps data (voxel) coordinates to world as ``world = A @ (voxel * scale + translate)
+ b`` where ``(A, b)`` is the layer ``affine`` (a ``(4, 4)`` homogeneous matrix, or a
``(3, 3)`` linear part with ``b = 0``). :class:`WorldToVoxel` inverts that:
``voxel = (A⁻¹ @ (world - b) - translate) / scale``. Without an affine no matrix is
involved, so ``voxel = (world - translate) / scale`` bit for bit. Axis order is napari's
``(z, y, x)`` throughout; rotation and shear are expressed through ``affine``.

The argument validators live in :mod:`napari_curved_sections._validation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WorldToVoxel:
    """The inverse of a napari layer's data → world transform (3 spatial axes).

    Attributes
    ----------
    scale : ndarray, shape (3,)
        World units per voxel along (z, y, x).
    translate : ndarray, shape (3,)
        World position of voxel (0, 0, 0) before the affine, world units.
    linear_inv : ndarray, shape (3, 3) or None
        Inverse of the affine's linear part; None when there is no affine.
    offset : ndarray, shape (3,)
        The affine's translation ``b`` (zeros without affine).
    """

    scale: np.ndarray
    translate: np.ndarray
    linear_inv: np.ndarray | None
    offset: np.ndarray

    @classmethod
    def from_layer(cls, scale=None, translate=None, affine=None) -> WorldToVoxel:
        """Validate napari-style ``scale``, ``translate`` and ``affine`` and invert them.

        Parameters
        ----------
        scale : sequence of 3 float, optional
            Non-zero, finite; default ones.
        translate : sequence of 3 float, optional
            Finite; default zeros.
        affine : array-like (4, 4) or (3, 3), or an object with ``affine_matrix``, optional
            Homogeneous data → world matrix (last row ``[0, 0, 0, 1]``) or its linear part.
        """
        s = _vector(scale, "scale", 1.0)
        if np.any(s == 0):
            raise ValueError(f"scale must be non-zero on every axis, got {s.tolist()}")
        t = _vector(translate, "translate", 0.0)
        lin_inv, b = None, np.zeros(3)
        if affine is not None:
            m = getattr(affine, "affine_matrix", affine)
            try:
                m = np.asarray(m, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(
                    f"affine must be a (4, 4) homogeneous or (3, 3) matrix, got {affine!r}"
                ) from None
            if m.shape == (4, 4):
                if not np.allclose(m[3], [0, 0, 0, 1]):
                    raise ValueError(
                        f"affine (4, 4) must have last row [0, 0, 0, 1], got {m[3].tolist()}"
                    )
                lin, b = m[:3, :3], m[:3, 3].copy()
            elif m.shape == (3, 3):
                lin = m
            else:
                raise ValueError(
                    f"affine must be (4, 4) homogeneous or (3, 3) linear for a 3D volume, got "
                    f"shape {m.shape}; drop non-spatial axes first"
                )
            if not np.isfinite(m).all():
                raise ValueError("affine contains NaN or inf; pass a finite matrix")
            if abs(np.linalg.det(lin)) < 1e-300 or np.linalg.cond(lin) > 1e14:
                raise ValueError("affine is singular (not invertible); fix the matrix")
            if not np.allclose(lin, np.eye(3), rtol=0, atol=0) or np.any(b):
                lin_inv = np.linalg.inv(lin)
            else:
                b = np.zeros(3)
        return cls(s, t, lin_inv, b)

    @property
    def packed(self) -> tuple[np.ndarray, bool]:
        """``(xf (6, 3), has_affine)`` in the layout the kernels expect."""
        xf = np.zeros((6, 3))
        if self.linear_inv is not None:
            xf[:3] = self.linear_inv
            xf[3] = self.offset
        xf[4] = self.translate
        xf[5] = self.scale
        return xf, self.linear_inv is not None

    def __call__(self, world) -> np.ndarray:
        """Voxel coordinates ``(..., 3)`` of world points ``(..., 3)`` (float64)."""
        w = np.asarray(world, dtype=np.float64)
        if self.linear_inv is not None:
            w = (w - self.offset) @ self.linear_inv.T
        return (w - self.translate) / self.scale

    def voxel_edges(self) -> np.ndarray:
        """World length of one voxel step along each data axis, shape (3,)."""
        if self.linear_inv is None:
            return np.abs(self.scale)
        lin = np.linalg.inv(self.linear_inv)
        return np.linalg.norm(lin * self.scale[None, :], axis=0)

    def downsampled(self, factors) -> WorldToVoxel:
        """The transform of a pyramid level whose voxel ``j`` is level-0 voxel ``j * f``."""
        return WorldToVoxel(
            self.scale * np.asarray(factors, float), self.translate, self.linear_inv, self.offset
        )


def _vector(value, name: str, default: float) -> np.ndarray:
    if value is None:
        return np.full(3, default)
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 numbers (z, y, x), got {value!r}") from None
    if v.shape != (3,):
        raise ValueError(
            f"{name} must have 3 entries (z, y, x) for a 3D volume, got shape {v.shape}; "
            "pass the spatial entries only"
        )
    if not np.isfinite(v).all():
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    return v
