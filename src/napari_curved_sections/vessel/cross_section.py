"""Cross-sections perpendicular to a marker curve: square planes spanned by ``N_φ`` and ``B_φ``.

The section at arc length ``s`` is centred on ``curve(s)``: pixel ``(i, j)`` lies at
``curve(s) + a_i N_φ(s) + b_j B_φ(s)`` with ``a_i = i · px − size / 2`` and ``b_j = j · px −
size / 2`` (``size`` rounded to an even number of pixels, so the curve is the centre pixel).
Rows follow ``N_φ``, columns ``B_φ``; the flat ``(row, col)`` position of a pixel is ``(a, b)``
(``origin = (−size / 2, −size / 2)``). A thick slab spreads layers along ``T``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .._validation import as_finite, as_positive
from ..flatten.flatmesh import FlatMesh
from ..geometry.arclength import check_arc, check_curve
from ..geometry.frames import frames_of, turn
from ..geometry.grids import centred_offsets, even_steps
from ..sampling.sampler import VolumeSampler
from ..sampling.texture import FlatImage
from . import _kernels
from .straighten import readonly


def section_grid(size: float, pixel_size: float) -> np.ndarray:
    """Offsets ``(m + 1,)`` of a centred square section's rows (and columns)."""
    return centred_offsets(size, pixel_size, "size")


def section_points(points, normal, binormal, offsets) -> np.ndarray:
    """World positions ``(..., n, n, 3)`` of sections centred on ``points`` (..., 3)."""
    lead = np.shape(points)[:-1]
    flat = [
        np.ascontiguousarray(np.reshape(v, (-1, 3)), np.float64)
        for v in (points, normal, binormal)
    ]
    offsets = np.ascontiguousarray(offsets, np.float64)
    out = np.empty((len(flat[0]), len(offsets), len(offsets), 3))
    _kernels.section_grid(*flat, offsets, out)
    return out.reshape((*lead, len(offsets), len(offsets), 3))


@dataclass(eq=False)
class CrossSection(FlatImage):
    """A section perpendicular to a curve: a :class:`FlatImage` on the plane ``(N_φ, B_φ)``.

    ``uv`` (and the flat position) of pixel ``(i, j)`` is its offset ``(a_i, b_j)`` from the
    curve along ``normal`` and ``binormal``; ``face`` is its triangle of :attr:`flat`.

    Attributes
    ----------
    s : float
        Arc length of the section.
    point : ndarray, shape (3,)
        ``curve(s)``, the centre pixel.
    tangent, normal, binormal : ndarray, shape (3,)
        ``T`` (the plane normal), ``N_φ`` (rows), ``B_φ`` (columns).
    offsets : ndarray, shape (n,)
        Offsets of rows (and columns) from the centre, world units.
    angle : float
        Rotation of ``N_φ`` about ``T`` from the rotation-minimizing ``N``, degrees.
    """

    s: float = 0.0
    point: np.ndarray = None
    tangent: np.ndarray = None
    normal: np.ndarray = None
    binormal: np.ndarray = None
    offsets: np.ndarray = None
    angle: float = 0.0
    _half: float = field(default=0.0, repr=False)

    def __post_init__(self):
        self._half = float(self.offsets[-1])
        readonly(
            self.data, self.coords, self.mask, self.uv, self.face, self.origin, self.point,
            self.tangent, self.normal, self.binormal, self.offsets,
        )  # fmt: skip

    @property
    def size(self) -> float:
        """Side of the square, ``(n − 1) · pixel_size``."""
        return 2 * self._half

    @cached_property
    def flat(self) -> FlatMesh:
        """The section's flat mesh: two triangles over the square (method ``"cross_section"``)."""
        h = self._half
        xy = np.array([[-h, -h], [h, -h], [-h, h], [h, h]])
        xyz = self.point + xy[:, :1] * self.normal + xy[:, 1:] * self.binormal
        return FlatMesh(
            xy=xy,
            xyz=xyz,
            uv=xy,
            faces=np.array([[0, 1, 2], [2, 1, 3]]),
            method="cross_section",
            normal=self.tangent.copy(),
            info={"s": self.s, "angle": self.angle},
        )

    def _locate(self, pts: np.ndarray) -> np.ndarray:
        """World positions of flat points ``(a, b)`` on the plane (NaN off the square)."""
        out = np.full((len(pts), 3), np.nan)
        on = np.all(np.abs(pts) <= self._half * (1 + 1e-12), axis=1)
        out[on] = self.point + pts[on, :1] * self.normal + pts[on, 1:] * self.binormal
        return out


def cross_section(
    curve,
    volume,
    s,
    *,
    size,
    pixel_size,
    up=None,
    angle=0.0,
    scale=None,
    translate=None,
    affine=None,
    order=1,
    thickness=0.0,
    slab="mean",
    memory_budget=None,
    fill_value=0,
    level=None,
) -> CrossSection:
    """The square section perpendicular to a marker curve at arc length ``s``.

    Parameters
    ----------
    curve : MarkerCurve
    volume : array or list of arrays
        numpy/dask/zarr ``(Z, Y, X)`` or ``(Z, Y, X, C ≤ 4)``, or a pyramid (largest first).
    s : float
        Arc length in ``[0, curve.length]``, world units.
    size : float
        Side of the square, world units (rounded to an even number of pixels).
    pixel_size : float
        World units per pixel.
    up : array_like (3,), optional
        Start normal direction of the frames (see :func:`rotation_minimizing_frames`);
        the same ``up`` and ``angle`` as a :func:`straighten` give sections whose rows
        are that CPR's columns.
    angle : float
        Rotation of the section about the curve, degrees.
    scale, translate, affine, order, thickness, slab, memory_budget, fill_value, level
        As in :func:`straighten`; the slab runs along the tangent.

    Returns
    -------
    CrossSection
        A :class:`FlatImage` with the section's frame.

    Raises
    ------
    TypeError
        ``curve`` is not a MarkerCurve.
    ValueError
        ``s`` outside ``[0, curve.length]``, ``size`` under one pixel, bad sampling options.
    """
    curve = check_curve(curve)
    try:
        s_val = float(s)
    except (TypeError, ValueError):
        raise ValueError(f"s must be one arc length (a number), got {s!r}") from None
    s_val = float(check_arc(s_val, curve.length))
    ps = as_positive(pixel_size, "pixel_size")
    size = as_positive(size, "size")
    angle = as_finite(angle, "angle")
    smp = VolumeSampler(
        volume,
        pixel_size=ps,
        scale=scale,
        translate=translate,
        affine=affine,
        order=order,
        fill_value=fill_value,
        thickness=thickness,
        slab=slab,
        memory_budget=memory_budget,
        level=level,
    )
    smp.check_output(
        lambda p: float(even_steps(size, p) + 1) ** 2,
        "the cross-section",
        directions=smp.n_layers > 1,
        hint="a smaller size",
    )
    offsets = section_grid(size, ps)
    m = len(offsets)
    x, t, n, b, _ = frames_of(curve, up).at(s_val)
    n, b = turn(n, b, angle)
    coords = section_points(x, n, b, offsets)
    dirs = np.broadcast_to(t, coords.shape) if smp.n_layers > 1 else None
    data, mask, stats = smp.sample(coords, dirs)
    uv = np.empty((m, m, 2))
    uv[..., 0] = offsets[:, None]
    uv[..., 1] = offsets[None, :]
    idx = np.arange(m, dtype=np.int32)
    return CrossSection(
        data=data,
        coords=coords,
        mask=mask,
        uv=uv,
        face=(np.add.outer(idx, idx) > m - 1).astype(np.int32),
        pixel_size=ps,
        origin=np.array([offsets[0], offsets[0]]),
        level=smp.level,
        read_stats=stats,
        s=s_val,
        point=x,
        tangent=t,
        normal=n,
        binormal=b,
        offsets=offsets,
        angle=angle,
    )
