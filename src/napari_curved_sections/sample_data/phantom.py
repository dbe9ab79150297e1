"""Procedural CT phantom of a human thorax and lower head, generated lazily chunk by chunk.

Conventions
-----------
World coordinates are ``(z, y, x)`` in millimetres, napari axis order, coordinates last:
points are ``(..., 3)`` arrays. The axes follow the radiological display convention so that
napari's default views look anatomical:

* ``z`` grows from head to feet (superior → inferior): the jaw sits near ``z = 0``, the top
  of the volume in coronal and sagittal views;
* ``y`` grows from front to back (anterior → posterior): the chest is at the top of an axial
  slice;
* ``x`` grows from the patient's right to the patient's left (the patient's left is on the
  right of the screen).

Every structure is analytic geometry (ellipses and ellipsoids whose size varies with ``z``,
tubes around polylines, extruded planar curves), evaluated with vectorized numpy. The same
code evaluates arbitrary points (:func:`evaluate_hu`, :func:`evaluate_labels`) and regular
grids (one dask chunk), so a chunk equals the direct evaluation at its voxel centres bit for
bit, whatever the chunking. Only elementwise IEEE operations (``+ - * /``, ``sqrt``,
``np.interp``, comparisons) touch per-voxel values, which is what makes the two paths agree.

Intensities are int16 Hounsfield units; the label volume is uint8 with ids given by
:data:`LABEL_NAMES`. The noise is a hash of the voxel's world position (quantized to
1/64 mm), so it is deterministic, reproducible per chunk and independent of the chunking.

Pyramid levels are evaluated *directly* at their own resolution: voxel ``i`` of level ``l``
lies at ``translate + i * scale * 2**l``, which is where napari draws it (napari maps pixel
``i`` of a level downsampled by ``f`` onto pixel ``i * f`` of level 0).
"""

from __future__ import annotations

import itertools
import threading
from dataclasses import dataclass, field
from functools import lru_cache

import dask.array as da
import numpy as np
from dask.base import tokenize
from dask.highlevelgraph import HighLevelGraph

__all__ = [
    "LABEL_NAMES",
    "Phantom",
    "evaluate_hu",
    "evaluate_labels",
    "make_phantom",
]

#: Label ids of the structures (0 is air outside the body).
LABEL_NAMES: dict[int, str] = {
    0: "background",
    1: "body",
    2: "lung",
    3: "spine",
    4: "rib",
    5: "sternum",
    6: "aorta",
    7: "branch vessels",
    8: "mandible",
    9: "teeth",
    10: "heart",
    11: "spinal canal",
    12: "airway",
}

# Hounsfield units of the tissues.
HU_AIR = -1000
HU_FAT = -100
HU_SOFT = 40
HU_LUNG = -800
HU_HEART = 45
HU_CSF = 15
HU_DISC = 80
HU_CORTICAL = 700
HU_CANCELLOUS = 220
HU_CARTILAGE = 150
HU_BLOOD = 300
HU_VESSEL_WALL = 60
HU_MANDIBLE_CORTEX = 1200
HU_MANDIBLE_CORE = 400
HU_DENTIN = 1000
HU_ENAMEL = 1500
NOISE_AMPLITUDE = 24  # HU; triangular noise in [-24, 24]

#: Physical field of view of the phantom in mm, ``(z, y, x)``.
EXTENT_MM = (400.0, 432.0, 432.0)
X_MID = 216.0

_SIZES = {
    # shape of level 0, number of levels, default chunks
    "small": ((160, 256, 256), 1, (4, 256, 256)),
    "large": ((1920, 1728, 1728), 5, (8, 256, 256)),
}


# --------------------------------------------------------------------------------------
# coordinate sets: a regular grid (one chunk) or a list of points, same interface
# --------------------------------------------------------------------------------------


class _Grid:
    """Voxel centres of a regular grid, given by three ascending 1-D coordinate vectors."""

    def __init__(self, z, y, x):
        self.z, self.y, self.x = z, y, x
        self.shape = (z.size, y.size, x.size)

    @property
    def empty(self):
        return 0 in self.shape

    def zyx(self):
        return self.z[:, None, None], self.y[None, :, None], self.x[None, None, :]

    def sub(self, lo, hi):
        """Index (slices) and sub-grid of the voxels inside the box ``[lo, hi]``."""
        key = []
        for v, a, b in zip((self.z, self.y, self.x), lo, hi, strict=True):
            key.append(slice(np.searchsorted(v, a, "left"), np.searchsorted(v, b, "right")))
        key = tuple(key)
        return key, _Grid(self.z[key[0]], self.y[key[1]], self.x[key[2]])


class _Points:
    """A flat list of points, given by three 1-D coordinate arrays of equal length."""

    def __init__(self, z, y, x):
        self.z, self.y, self.x = z, y, x
        self.shape = z.shape

    @property
    def empty(self):
        return self.z.size == 0

    def zyx(self):
        return self.z, self.y, self.x

    def sub(self, lo, hi):
        inside = (
            (self.z >= lo[0])
            & (self.z <= hi[0])
            & (self.y >= lo[1])
            & (self.y <= hi[1])
            & (self.x >= lo[2])
            & (self.x <= hi[2])
        )
        idx = np.flatnonzero(inside)
        return idx, _Points(self.z[idx], self.y[idx], self.x[idx])


def _put(arr, key, mask, value):
    """``arr[key][mask] = value`` for slice keys (views) and index keys (copies) alike."""
    arr[key] = np.where(mask, value, arr[key])


# --------------------------------------------------------------------------------------
# primitives
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Tube:
    """Tube of varying radius around a polyline; optional anisotropic z scaling.

    ``depth = r(t) - distance`` is positive inside; it is the maximum over segments.
    """

    points: np.ndarray  # (n, 3) world mm
    radii: np.ndarray  # (n,)
    z_scale: float = 1.0  # distances in z are multiplied by this (flattened cross-sections)

    @property
    def boxes(self):
        a, b = self.points[:-1], self.points[1:]
        r = np.maximum(self.radii[:-1], self.radii[1:])[:, None]
        r = r * np.array([1.0 / self.z_scale, 1.0, 1.0])
        return np.minimum(a, b) - r, np.maximum(a, b) + r

    @property
    def box(self):
        lo, hi = self.boxes
        return lo.min(axis=0), hi.max(axis=0)

    def depth(self, cs):
        """Signed depth (mm, > 0 inside) at the coordinate set ``cs``; -inf far away."""
        out = np.full(cs.shape, -np.inf)
        los, his = self.boxes
        s = self.z_scale
        for i in range(len(self.points) - 1):
            key, sub = cs.sub(los[i], his[i])
            if sub.empty:
                continue
            z, y, x = sub.zyx()
            a, b = self.points[i], self.points[i + 1]
            abz, aby, abx = (b[0] - a[0]) * s, b[1] - a[1], b[2] - a[2]
            ab2 = abz * abz + aby * aby + abx * abx
            dz, dy, dx = (z - a[0]) * s, y - a[1], x - a[2]
            t = np.clip((dz * abz + dy * aby + dx * abx) / ab2, 0.0, 1.0)
            qz, qy, qx = dz - t * abz, dy - t * aby, dx - t * abx
            r = self.radii[i] + t * (self.radii[i + 1] - self.radii[i])
            d = r - np.sqrt(qz * qz + qy * qy + qx * qx)
            out[key] = np.maximum(out[key], d)
        return out


def _catmull_rom(ctrl, n_per_span=8):
    """Dense samples of a centripetal-free (uniform) Catmull-Rom spline through ``ctrl``."""
    p = np.asarray(ctrl, dtype=float)
    ext = np.vstack([2 * p[0] - p[1], p, 2 * p[-1] - p[-2]])
    t = np.linspace(0.0, 1.0, n_per_span, endpoint=False)[:, None]
    out = []
    for i in range(1, len(ext) - 2):
        p0, p1, p2, p3 = ext[i - 1], ext[i], ext[i + 1], ext[i + 2]
        out.append(
            0.5
            * (
                2 * p1
                + (-p0 + p2) * t
                + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
            )
        )
    out.append(p[-1:])
    return np.vstack(out)


def _resample(poly, n):
    """``n`` points at equal arc length along a polyline."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, poly[:, k]) for k in range(poly.shape[1])], axis=1)


def _tube_along(ctrl, r0, r1, n_per_span=6, z_scale=1.0):
    pts = _catmull_rom(ctrl, n_per_span)
    radii = np.linspace(r0, r1, len(pts))
    return _Tube(pts, radii, z_scale)


# --------------------------------------------------------------------------------------
# anatomy (module-level geometry, built once)
# --------------------------------------------------------------------------------------

# body outline keyframes: z, half-width a (x), half-depth b (y), centre y
_BODY_KEYS = np.array(
    [
        [0.0, 80.0, 95.0, 200.0],  # lower head (mouth, jaw)
        [60.0, 78.0, 92.0, 205.0],
        [95.0, 58.0, 62.0, 235.0],  # neck
        [115.0, 60.0, 64.0, 235.0],
        [150.0, 150.0, 108.0, 232.0],  # shoulders → thorax
        [175.0, 165.0, 112.0, 232.0],
        [400.0, 160.0, 115.0, 232.0],
    ]
)
_FAT_MM = 12.0

_ZM = 60.0  # axial plane of the mandible body
_STERNUM_Z = (170.0, 325.0)
_STERNUM_W = np.array([[170.0, 28.0], [205.0, 26.0], [215.0, 18.0], [300.0, 17.0], [325.0, 8.0]])
_STERNUM_T = 7.0  # half-thickness (y)
_STERNUM_BEHIND_SKIN = 16.0


def _body_params(z):
    k = _BODY_KEYS
    return (
        np.interp(z, k[:, 0], k[:, 1]),
        np.interp(z, k[:, 0], k[:, 2]),
        np.interp(z, k[:, 0], k[:, 3]),
    )


def _sternum_y(z):
    _, b, yc = _body_params(z)
    return yc - b + _STERNUM_BEHIND_SKIN


# standard right rib, (x offset from the midline (negative = patient right), y)
_RIB_XY = np.array(
    [
        [-26.0, 314.0],  # at the transverse process
        [-70.0, 322.0],  # angle of the rib
        [-122.0, 292.0],
        [-143.0, 228.0],  # lateral
        [-122.0, 165.0],
        [-72.0, 136.0],  # end of bone, start of costal cartilage
        [-16.0, 0.0],  # sternum junction; y filled in per rib
    ]
)
_RIB_R = 4.5
_N_RIBS = 12
_N_TRUE_RIBS = 7


@dataclass(frozen=True)
class _Anatomy:
    ribs: list  # list of (bone _Tube, cartilage _Tube or None)
    rib_centrelines: dict  # (k, side) -> (n, 3) control points incl. cartilage
    aorta: _Tube
    aorta_ctrl: np.ndarray
    branches: list
    airway: list
    mandible: list
    mandible_ctrl: np.ndarray
    teeth: list
    spine_z: tuple = (0.0, 400.0)
    extra: dict = field(default_factory=dict)


def _rib_ctrl(k, side):
    """Control points (z, y, x) of rib ``k`` (1-based), ``side`` +1 left / -1 right."""
    z_post = 152.0 + 20.0 * (k - 1)
    f = min(1.0, 0.55 + 0.45 * (k - 1) / 3.0)  # upper ribs are shorter
    xy = _RIB_XY.copy()
    n = len(xy) if k <= _N_TRUE_RIBS else (5 if k <= 10 else 4)
    xy = xy[:n]
    xoff = xy[:, 0] * np.where(np.arange(n) == 0, 1.0, f)
    t = np.linspace(0.0, 1.0, len(_RIB_XY))[:n]
    z = z_post + 35.0 * (3 * t**2 - 2 * t**3)
    y = xy[:, 1].copy()
    if k <= _N_TRUE_RIBS:
        y[-1] = _sternum_y(z[-1])
        xoff[-1] = -np.interp(z[-1], _STERNUM_W[:, 0], _STERNUM_W[:, 1]) + 4.0
        y[-2] = 0.5 * (y[-2] + y[-1]) + 6.0
    # keep the upper (narrower) ribs inside the body front
    return np.stack([z, y, X_MID + side * -xoff], axis=1)


@lru_cache(maxsize=1)
def _anatomy() -> _Anatomy:
    ribs, cl = [], {}
    for k in range(1, _N_RIBS + 1):
        for side in (-1, 1):
            ctrl = _rib_ctrl(k, side)
            cl[k, side] = ctrl
            dense = _catmull_rom(ctrl, 6)
            if k <= _N_TRUE_RIBS:
                cut = 6 * (len(ctrl) - 2) + 1  # bone up to the penultimate control point
                bone = _Tube(dense[:cut], np.full(cut, _RIB_R))
                cart = _Tube(dense[cut - 1 :], np.full(len(dense) - cut + 1, _RIB_R - 0.5))
            else:
                bone = _Tube(dense, np.linspace(_RIB_R, _RIB_R - 1.5, len(dense)))
                cart = None
            ribs.append((bone, cart))

    aorta_ctrl = np.array(
        [
            [305.0, 192.0, 228.0],  # aortic root, in the heart
            [265.0, 178.0, 226.0],  # ascending
            [215.0, 178.0, 225.0],
            [190.0, 190.0, 231.0],
            [181.0, 212.0, 242.0],  # top of the arch
            [192.0, 243.0, 251.0],
            [225.0, 264.0, 252.0],  # descending
            [290.0, 268.0, 249.0],
            [400.0, 268.0, 242.0],
        ]
    )
    aorta = _tube_along(aorta_ctrl, 14.0, 11.0, 8)
    branches = [
        # brachiocephalic trunk → right common carotid
        _tube_along([[186, 192, 229], [155, 190, 199], [125, 198, 195], [60, 205, 188],
                     [5, 205, 185]], 7.0, 4.0),
        # right subclavian, from the end of the brachiocephalic trunk
        _tube_along([[128, 198, 195], [148, 214, 142], [158, 215, 85]], 5.0, 4.0),
        # left common carotid
        _tube_along([[183, 203, 238], [140, 206, 245], [80, 210, 247], [5, 210, 250]],
                    4.5, 3.8),
        # left subclavian
        _tube_along([[184, 220, 247], [160, 226, 262], [148, 222, 300], [158, 215, 348]],
                    5.5, 4.5),
    ]  # fmt: skip
    airway = [
        _tube_along([[80, 192, 216], [150, 206, 216], [238, 220, 216]], 9.0, 8.0),
        _tube_along([[236, 220, 216], [268, 228, 184], [292, 236, 160]], 6.5, 4.0),
        _tube_along([[236, 220, 216], [272, 230, 250], [296, 236, 272]], 6.0, 4.0),
    ]
    phi = np.linspace(-np.pi / 2, np.pi / 2, 13)
    horseshoe = np.stack(
        [
            np.full_like(phi, _ZM),
            126.0 + 84.0 * (1.0 - np.cos(phi)) ** 1.2,
            X_MID + 52.0 * np.sin(phi),
        ],
        axis=1,
    )
    mand_dense = _catmull_rom(horseshoe, 4)
    mandible = [
        _Tube(mand_dense, np.full(len(mand_dense), 6.0), z_scale=0.5),  # body: 12 × 6 mm
        _tube_along([horseshoe[0], [30.0, 222.0, 163.0], [4.0, 228.0, 162.0]], 6.0, 5.0,
                    z_scale=0.6),  # right ramus
        _tube_along([horseshoe[-1], [30.0, 222.0, 269.0], [4.0, 228.0, 270.0]], 6.0, 5.0,
                    z_scale=0.6),  # left ramus
    ]  # fmt: skip
    # 14 lower teeth at equal arc length on the alveolar crest, crowns above the mandible
    crest = _resample(mand_dense[6:-6], 14)
    teeth = []
    for j, c in enumerate(crest):
        r = 2.8 + 1.2 * abs(j - 6.5) / 6.5  # molars are wider than incisors
        top, bottom = np.array([_ZM - 21.0, c[1], c[2]]), np.array([_ZM + 2.0, c[1], c[2]])
        teeth.append(_Tube(np.stack([top, bottom]), np.array([r, r * 0.6])))
    return _Anatomy(
        ribs=ribs,
        rib_centrelines=cl,
        aorta=aorta,
        aorta_ctrl=aorta_ctrl,
        branches=branches,
        airway=airway,
        mandible=mandible,
        mandible_ctrl=horseshoe,
        teeth=teeth,
    )


# --------------------------------------------------------------------------------------
# painting
# --------------------------------------------------------------------------------------


def _ellipsoid(cs, centre, semi):
    z, y, x = cs.zyx()
    u = (z - centre[0]) / semi[0]
    v = (y - centre[1]) / semi[1]
    w = (x - centre[2]) / semi[2]
    return u * u + v * v + w * w


def _paint_tube_bone(cs, hu, lab, tube, label, cortex=1.5, hu_cortex=HU_CORTICAL,
                     hu_core=HU_CANCELLOUS):  # fmt: skip
    key, sub = cs.sub(*tube.box)
    if sub.empty:
        return
    d = tube.depth(sub)
    inside = d > 0
    _put(hu, key, inside, np.where(d < cortex, hu_cortex, hu_core))
    _put(lab, key, inside, label)


def _paint_vessels(cs, hu, lab, tubes_labels, wall=1.5):
    """Paint a vessel tree: all walls first, then all lumens, so branches stay open."""
    done = []
    for tube, label in tubes_labels:
        key, sub = cs.sub(*tube.box)
        if sub.empty:
            continue
        d = tube.depth(sub)
        _put(hu, key, d > 0, HU_VESSEL_WALL)
        _put(lab, key, d > 0, label)
        done.append((key, d, label))
    for key, d, label in done:
        _put(hu, key, d >= wall, HU_BLOOD)
        _put(lab, key, d >= wall, label)


def _paint_body(cs, hu, lab):
    z, y, x = cs.zyx()
    a, b, yc = _body_params(z)
    u, v = (x - X_MID) / a, (y - yc) / b
    body = u * u + v * v < 1.0
    u, v = (x - X_MID) / (a - _FAT_MM), (y - yc) / (b - _FAT_MM)
    inner = u * u + v * v < 1.0
    hu[...] = np.where(inner, HU_SOFT, np.where(body, HU_FAT, HU_AIR))
    lab[...] = np.where(body, 1, 0)
    return inner


def _paint_lungs(cs, hu, lab, inner):
    lo, hi = np.array([140.0, 140.0, 70.0]), np.array([400.0, 335.0, 362.0])
    key, sub = cs.sub(lo, hi)
    if sub.empty:
        return
    right = _ellipsoid(sub, (272.0, 240.0, 146.0), (128.0, 90.0, 64.0)) < 1.0
    left = _ellipsoid(sub, (278.0, 240.0, 288.0), (130.0, 90.0, 60.0)) < 1.0
    lung = (right | left) & inner[key]
    _put(hu, key, lung, HU_LUNG)
    _put(lab, key, lung, 2)


def _paint_heart(cs, hu, lab):
    c, s = (318.0, 188.0, 236.0), (56.0, 54.0, 68.0)
    key, sub = cs.sub(np.subtract(c, s), np.add(c, s))
    if sub.empty:
        return
    inside = _ellipsoid(sub, c, s) < 1.0
    _put(hu, key, inside, HU_HEART)
    _put(lab, key, inside, 10)


def _spine_params(z):
    """Per-z vertebral geometry: centre y, half-width, half-depth, canal radius, body flag."""
    yv = np.interp(z, [0.0, 120.0, 175.0, 400.0], [252.0, 255.0, 290.0, 292.0])
    rx = np.interp(z, [0.0, 120.0, 175.0, 400.0], [13.0, 14.0, 21.0, 24.0])
    ry = np.interp(z, [0.0, 120.0, 175.0, 400.0], [10.0, 11.0, 17.0, 19.0])
    rc = np.interp(z, [0.0, 120.0, 175.0, 400.0], [7.0, 7.0, 7.5, 7.5])
    period = 22.0
    phase = z - period * np.floor(z / period)
    in_body = phase >= 5.0  # 5 mm disc then 17 mm vertebra
    return yv, rx, ry, rc, in_body


def _paint_spine(cs, hu, lab):
    lo, hi = np.array([-1e9, 220.0, X_MID - 40.0]), np.array([1e9, 350.0, X_MID + 40.0])
    key, sub = cs.sub(lo, hi)
    if sub.empty:
        return
    h, lb = hu[key], lab[key]
    z, y, x = sub.zyx()
    yv, rx, ry, rc, in_body = _spine_params(z)
    # vertebral body (cortical shell around cancellous bone) or disc
    u, v = (x - X_MID) / rx, (y - yv) / ry
    e = u * u + v * v
    u, v = (x - X_MID) / (rx - 1.8), (y - yv) / (ry - 1.8)
    core = u * u + v * v < 1.0
    body = e < 1.0
    val = np.where(in_body, np.where(core, HU_CANCELLOUS, HU_CORTICAL), HU_DISC)
    h = np.where(body, val, h)
    lb = np.where(body, 3, lb)
    # neural arch: ring around the canal, transverse and spinous processes
    yc = yv + ry + rc + 1.0
    dx, dy = x - X_MID, y - yc
    rr = dx * dx + dy * dy
    ring = (rr < (rc + 4.5) * (rc + 4.5)) & (dy > -rc - 1.0)
    transverse = (np.abs(dy) < 4.0) & (np.abs(dx) < 30.0)
    spinous = (np.abs(dx) < 3.5) & (dy > 0.0) & (dy < rc + 26.0)
    arch = (ring | transverse | spinous) & in_body & ~body
    h = np.where(arch, HU_CORTICAL - 100, h)
    lb = np.where(arch, 3, lb)
    canal = rr < rc * rc
    h = np.where(canal, HU_CSF, h)
    lb = np.where(canal, 11, lb)
    hu[key], lab[key] = h, lb


def _paint_sternum(cs, hu, lab):
    lo = np.array([_STERNUM_Z[0], 100.0, X_MID - 30.0])
    hi = np.array([_STERNUM_Z[1], 160.0, X_MID + 30.0])
    key, sub = cs.sub(lo, hi)
    if sub.empty:
        return
    z, y, x = sub.zyx()
    w = np.interp(z, _STERNUM_W[:, 0], _STERNUM_W[:, 1])
    ys = _sternum_y(z)
    u, v = (x - X_MID) / w, (y - ys) / _STERNUM_T
    bone = u * u + v * v < 1.0
    u, v = (x - X_MID) / (w - 1.5), (y - ys) / (_STERNUM_T - 1.5)
    core = u * u + v * v < 1.0
    _put(hu, key, bone, np.where(core, HU_CANCELLOUS, HU_CORTICAL))
    _put(lab, key, bone, 5)


def _paint_airway(cs, hu, lab, tube):
    key, sub = cs.sub(*tube.box)
    if sub.empty:
        return
    d = tube.depth(sub)
    inside = d > 0
    _put(hu, key, inside, np.where(d < 1.5, HU_SOFT, HU_AIR))
    _put(lab, key, inside, 12)


def _paint_tooth(cs, hu, lab, tube):
    key, sub = cs.sub(*tube.box)
    if sub.empty:
        return
    d = tube.depth(sub)
    z = sub.zyx()[0]
    inside = d > 0
    crown = z < _ZM - 11.0
    _put(hu, key, inside, np.where(crown & (d < 1.3), HU_ENAMEL, HU_DENTIN))
    _put(lab, key, inside, 9)


def _noise(cs):
    """Deterministic triangular noise in HU: a hash of the position quantized to 1/64 mm."""
    z, y, x = cs.zyx()
    with np.errstate(over="ignore"):
        qz = np.round(z * 64.0).astype(np.int64).view(np.uint64)
        qy = np.round(y * 64.0).astype(np.int64).view(np.uint64)
        qx = np.round(x * 64.0).astype(np.int64).view(np.uint64)
        h = (
            qz * np.uint64(0x9E3779B97F4A7C15)
            ^ qy * np.uint64(0xC2B2AE3D27D4EB4F)
            ^ qx * np.uint64(0x165667B19E3779F9)
        )
        h ^= h >> np.uint64(31)
        h *= np.uint64(0xBF58476D1CE4E5B9)
        h ^= h >> np.uint64(29)
        h *= np.uint64(0x94D049BB133111EB)
        h ^= h >> np.uint64(32)
    a = (h & np.uint64(0xFF)).astype(np.int16)
    b = ((h >> np.uint64(8)) & np.uint64(0xFF)).astype(np.int16)
    return (a + b - 255) * NOISE_AMPLITUDE // 255


def _render(cs, noise=True):
    """Hounsfield units (int16) and labels (uint8) on a coordinate set."""
    an = _anatomy()
    hu = np.empty(cs.shape, dtype=np.int16)
    lab = np.empty(cs.shape, dtype=np.uint8)
    if cs.empty:
        return hu, lab
    inner = _paint_body(cs, hu, lab)
    _paint_lungs(cs, hu, lab, inner)
    _paint_heart(cs, hu, lab)
    for tube in an.airway:
        _paint_airway(cs, hu, lab, tube)
    _paint_spine(cs, hu, lab)
    for bone, cart in an.ribs:
        _paint_tube_bone(cs, hu, lab, bone, 4)
        if cart is not None:
            _paint_tube_bone(cs, hu, lab, cart, 4, 1.0, HU_CARTILAGE + 60, HU_CARTILAGE)
    _paint_sternum(cs, hu, lab)
    _paint_vessels(cs, hu, lab, [(an.aorta, 6)] + [(t, 7) for t in an.branches])
    for tube in an.mandible:
        _paint_tube_bone(cs, hu, lab, tube, 8, 1.5, HU_MANDIBLE_CORTEX, HU_MANDIBLE_CORE)
    for tube in an.teeth:
        _paint_tooth(cs, hu, lab, tube)
    if noise:
        n = _noise(cs)
        hu += np.where(lab > 0, n, n // 4)  # quieter air outside the body
    return hu, lab


def _as_points(points):
    p = np.asarray(points, dtype=float)
    if p.shape[-1:] != (3,):
        raise ValueError(f"points must have shape (..., 3), got {p.shape}")
    flat = p.reshape(-1, 3)
    return _Points(flat[:, 0].copy(), flat[:, 1].copy(), flat[:, 2].copy()), p.shape[:-1]


def evaluate_hu(points, *, noise=True):
    """Evaluate the phantom's CT intensity at arbitrary world points.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        World coordinates ``(z, y, x)`` in mm.
    noise : bool, optional
        Add the deterministic position-hashed noise (as the volumes do). Default True.

    Returns
    -------
    hu : ndarray of int16, shape (...)
        Hounsfield units.

    Examples
    --------
    >>> evaluate_hu([[200.0, 5.0, 5.0]], noise=False)  # outside the body: air
    array([-1000], dtype=int16)
    """
    cs, shape = _as_points(points)
    return _render(cs, noise)[0].reshape(shape)


def evaluate_labels(points):
    """Evaluate the phantom's structure label at arbitrary world points.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        World coordinates ``(z, y, x)`` in mm.

    Returns
    -------
    labels : ndarray of uint8, shape (...)
        Label ids, see :data:`LABEL_NAMES`.
    """
    cs, shape = _as_points(points)
    return _render(cs, False)[1].reshape(shape)


# --------------------------------------------------------------------------------------
# lazy volumes
# --------------------------------------------------------------------------------------


class _ChunkFunction:
    """Renders one chunk of one level; counts its calls (thread-safe) for tests."""

    def __init__(self, scale, translate, what):
        self.scale = np.asarray(scale, dtype=float)
        self.translate = np.asarray(translate, dtype=float)
        self.what = what
        self.calls = 0
        self._lock = threading.Lock()

    def coords(self, location):
        """World coordinate vectors of the voxels ``location = [(start, stop)] * 3``."""
        return [
            self.translate[k] + np.arange(a, b, dtype=np.int64) * self.scale[k]
            for k, (a, b) in enumerate(location)
        ]

    def __getstate__(self):
        # shipped to dask.distributed workers: a lock cannot be pickled (and call counts
        # are per process anyway)
        state = self.__dict__.copy()
        del state["_lock"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._lock = threading.Lock()

    def __call__(self, location):
        """Render the chunk ``location = ((z0, z1), (y0, y1), (x0, x1))`` (voxel indices)."""
        with self._lock:
            self.calls += 1
        hu, lab = _render(_Grid(*self.coords(location)), noise=self.what == "hu")
        return hu if self.what == "hu" else lab


def _level_array(shape, chunks, scale, translate, what):
    """One lazy level: a graph of independent tasks, one :class:`_ChunkFunction` call each.

    The graph is written out directly (like ``da.map_blocks`` without inputs, but about ten
    times faster to build for the ~12k chunks of the large level 0).
    """
    fn = _ChunkFunction(scale, translate, what)
    dtype = np.int16 if what == "hu" else np.uint8
    chunks = da.core.normalize_chunks(
        tuple(min(c, s) for c, s in zip(chunks, shape, strict=True)), shape
    )
    name = f"phantom-{what}-" + tokenize(shape, chunks, tuple(scale), tuple(translate), what)
    starts = [np.concatenate([[0], np.cumsum(c)]).tolist() for c in chunks]
    dsk = {
        (name, *idx): (fn, tuple((starts[k][i], starts[k][i + 1]) for k, i in enumerate(idx)))
        for idx in itertools.product(*(range(len(c)) for c in chunks))
    }
    graph = HighLevelGraph.from_collections(name, dsk, dependencies=())
    arr = da.Array(graph, name, chunks, dtype=dtype, meta=np.empty((0, 0, 0), dtype=dtype))
    return arr, fn


@dataclass
class Phantom:
    """A lazily generated CT phantom.

    Attributes
    ----------
    levels : list of dask.array.Array
        int16 Hounsfield volumes, largest first; level ``l`` is downsampled ``2**l`` times
        along every axis and evaluated directly at its own resolution.
    scale : ndarray, shape (3,)
        Voxel spacing of level 0 in mm, ``(z, y, x)``.
    translate : ndarray, shape (3,)
        World position (mm) of voxel ``(0, 0, 0)``.
    curves : dict of str to ndarray, shape (n, 3)
        Example marker curves in world mm: ``"aorta"`` (arch centreline), ``"coons_1"`` …
        ``"coons_4"`` (anterior chest wall along ribs 2–5 and across the sternum, top to
        bottom, each running in increasing ``x``) and ``"jaw"`` (horseshoe along the mandible
        in one axial plane).
    labels : list of dask.array.Array
        uint8 label volumes matching ``levels``; ids in ``label_names``.
    label_names : dict of int to str
        Structure name of each label id.
    """

    levels: list
    scale: np.ndarray
    translate: np.ndarray
    curves: dict
    labels: list
    label_names: dict
    _chunk_functions: list = field(default_factory=list, repr=False)

    @property
    def level_scales(self):
        """Voxel spacing (mm) of every level, ``(n_levels, 3)``."""
        return np.array([self.scale * 2**lvl for lvl in range(len(self.levels))])

    @property
    def nbytes(self):
        """Virtual size of level 0 in bytes."""
        return self.levels[0].nbytes


def example_curves():
    """Example marker curves lying in the phantom's structures.

    Returns
    -------
    curves : dict of str to ndarray of float, shape (n, 3)
        World ``(z, y, x)`` mm control points; see :class:`Phantom`.
    """
    an = _anatomy()
    dense = _catmull_rom(an.aorta_ctrl, 8)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    # the arch, from the ascending aorta (past the root) to the upper descending aorta
    after_top = np.arange(len(dense)) > np.argmin(dense[:, 0])
    keep = (s > 25.0) & ~(after_top & (dense[:, 0] > 290.0))
    curves = {"aorta": _resample(dense[keep], 8)}
    for i, k in enumerate((2, 3, 4, 5), start=1):
        right = an.rib_centrelines[k, -1][[3, 5, 6]]  # lateral, end of bone, junction
        left = an.rib_centrelines[k, 1][[6, 5, 3]]
        mid = 0.5 * (right[-1] + left[0])
        mid[1] = _sternum_y(mid[0])
        curves[f"coons_{i}"] = np.vstack([right, mid, left])
    curves["jaw"] = _resample(_catmull_rom(an.mandible_ctrl, 4)[2:-2], 7)
    return curves


def make_phantom(size="small", *, chunks=None):
    """Build the lazy phantom.

    Parameters
    ----------
    size : {"small", "large"}
        ``"small"``: 160 × 256 × 256 voxels of 2.5 × 1.6875 × 1.6875 mm, one level (20 MB).
        ``"large"``: 1920 × 1728 × 1728 voxels of 0.2083 × 0.25 × 0.25 mm (11.5 GB virtual),
        five pyramid levels, generated on demand.
    chunks : tuple of 3 int, optional
        Chunk shape of every level (clipped to the level's shape). Defaults to
        ``(4, 256, 256)`` (small) and ``(8, 256, 256)`` (large): thin in z, so an axial
        slice touches one layer of chunks (napari's first slice of the small sample costs
        a tenth of what ``(32, 128, 128)`` chunks cost).

    Returns
    -------
    Phantom
        Levels, scale, translate, example curves and label volumes.
    """
    if size not in _SIZES:
        raise ValueError(f"size must be one of {sorted(_SIZES)}, got {size!r}")
    shape0, n_levels, default_chunks = _SIZES[size]
    chunks = tuple(int(c) for c in (default_chunks if chunks is None else chunks))
    if len(chunks) != 3 or min(chunks) < 1:
        raise ValueError(f"chunks must be 3 positive integers, got {chunks!r}")
    scale = np.array([e / s for e, s in zip(EXTENT_MM, shape0, strict=True)])
    translate = scale / 2.0
    levels, labels, fns = [], [], []
    for lvl in range(n_levels):
        f = 2**lvl
        shape = tuple(-(-s // f) for s in shape0)
        hu, fn_hu = _level_array(shape, chunks, scale * f, translate, "hu")
        lab, fn_lab = _level_array(shape, chunks, scale * f, translate, "labels")
        levels.append(hu)
        labels.append(lab)
        fns.append({"hu": fn_hu, "labels": fn_lab})
    return Phantom(
        levels=levels,
        scale=scale,
        translate=translate,
        curves=example_curves(),
        labels=labels,
        label_names=dict(LABEL_NAMES),
        _chunk_functions=fns,
    )
