"""Radial planes flattening (methods §4.3, thesis §5.3) and its multiresolution rule (§4.8).

Around the focus ``P_0 = P(u_0, v_0)`` with unit normal ``N_0`` and tangent reference
direction ``V_a`` (``V_b = N_0 × V_a``), the half-plane spanned by ``N_0`` and
``V_θ = cos θ V_a + sin θ V_b`` cuts the surface in a curve leaving ``P_0`` along ``V_θ``.
Each curve, traced through the triangulated surface, becomes the straight flat ray at
angle ``θ`` from the flat focus ``(0, 0)``, every point at its arc length ``r`` from
``P_0``. Flat coordinates: ``xy[:, 0] = r cos θ`` (along ``V_a``), ``xy[:, 1] = r sin θ``
(along ``V_b``), so the flat mesh is counter-clockwise when seen against ``N_0``.

Discretization (all in world units):

* the surface is triangulated once per ``steps`` (the grid mesh of
  :meth:`Surface.mesh_from_grid`); :class:`RadialFlattener` keeps that mesh and its edge
  adjacency, so moving the focus only re-traces;
* each plane is walked edge to edge through the mesh from the face containing the focus;
  the walk stops at the mesh boundary, or where the curve crosses the axis
  ``P_0 + t N_0`` (leaving the half-plane: a half-plane that re-enters the surface
  contributes only its first connected piece);
* each trace is resampled every ``dr`` of its arc length (default: the mean mesh edge
  length) plus its end point. A ray's vertices are these samples, all *on* the mesh; its
  flat radii are the cumulative 3D chord lengths between consecutive vertices, so flat
  lengths along a ray equal the 3D polyline lengths exactly. Vertex ``(u, v)`` comes from
  the barycentric position in the traversed face;
* consecutive rays are joined at matching radii (see ``_radial_kernels.stitch``).
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass

import numpy as np

from .._validation import as_positive
from ..geometry.mesh_surface import MeshSurface
from ._radial_flattener import FULL_DTHETA, MAX_COARSE_DTHETA, RadialFlattener, _as_steps
from .flatmesh import FlatMesh
from .focus import default_focus


def flatten_radial(surface, focus, *, dtheta=FULL_DTHETA, reference=None, steps=None) -> FlatMesh:
    """Radial planes flattening around a focus point (methods §4.3, thesis §5.3).

    Parameters
    ----------
    surface : Surface or MeshSurface
        Ruled, Coons or parametric surface, world units; or a disk-topology mesh
        (``steps`` is then the world sampling step along each ray).
    focus : (float, float)
        Surface parameters ``(u_0, v_0)`` of the focus ``P_0`` (for a mesh: a 3D world point,
        its nearest mesh point is used, or None: nearest the area centroid); may lie on the
        boundary
        (then only the rays entering the surface exist) or at a degenerate pole (the
        normal is the limit from inside the domain).
    dtheta : float, default 0.5
        Angular step between planes, degrees, ``0 < dtheta <= 45``. Rays lie at
        ``θ_i = i·dtheta`` for ``i·dtheta < 360``.
    reference : None, float or array_like (3,), optional
        The direction of ``θ = 0``, ``V_a``. ``None``: ``P_u`` at the focus projected onto
        the tangent plane (``P_v`` if ``P_u`` vanishes there). A number: that default
        rotated by this angle in degrees about ``N_0`` (towards ``V_b``). A 3D vector
        ``(z, y, x)``: its projection onto the tangent plane.
    steps : (float, float), optional
        Parameter steps ``(du, dv)`` of the triangulation traced through; default about
        20,000 triangles (see :class:`RadialFlattener`). Meshes are cached per
        ``(surface, steps)``, so repeated calls only re-trace.

    Returns
    -------
    FlatMesh
        ``method="radial"``; vertex 0 is the focus at ``focus_xy = (0, 0)``;
        ``normal`` is ``N_0``; ``lines`` are the rays (vertex-index polylines starting at
        the focus, one per non-empty ray), flat-straight at angles ``info["ray_theta"]``
        (degrees) with lengths equal to their 3D polyline lengths. ``info`` also holds
        ``steps``, ``dr``, ``dtheta``, ``reference`` (``V_a``), ``tangent_b`` (``V_b``),
        ``focus_xyz`` and ``ray_stop`` (why each ray ended, codes in
        ``_radial_kernels``). Flat triangles are counter-clockwise by construction;
        anything degenerate shows in :meth:`FlatMesh.flipped`.

    Raises
    ------
    ValueError
        Bad arguments, a focus from which no plane enters the surface, or a surface
        too degenerate to triangulate.

    Notes
    -----
    3D vertex positions lie on the triangulated surface (within its chord error of the
    exact surface), ``uv`` are exact barycentric parameters of those points.
    """
    if isinstance(surface, MeshSurface):  # traced on the mesh itself (methods §10.2)
        from .mesh import flatten_mesh_radial

        return flatten_mesh_radial(surface, focus, dtheta=dtheta, reference=reference, steps=steps)
    return _cached_flattener(surface, steps)(focus, dtheta, reference)


# ---- multiresolution (methods §4.8) --------------------------------------------------------
@dataclass(frozen=True)
class CoarseSteps:
    """A radial flattening resolution that fits a frame budget.

    Attributes
    ----------
    steps : (float, float)
        Mesh parameter steps ``(du, dv)``.
    dtheta : float
        Angular step, degrees (``<= 6``).
    predicted_ms : float
        Predicted flattening time on this machine, milliseconds.
    full_steps : (float, float)
        The full-quality steps it was derived from.
    full_predicted_ms : float
        Predicted time at full quality (``dtheta = 0.5``, ``full_steps``).
    """

    steps: tuple[float, float]
    dtheta: float
    predicted_ms: float
    full_steps: tuple[float, float]
    full_predicted_ms: float


_COST: dict[str, float] = {}


def measured_cost() -> tuple[float, float]:
    """``(seconds per call, seconds per ray sample)`` of radial flattening on this machine.

    Measured once per process (then cached) by flattening a built-in wavy test surface at
    two angular steps (best of 7 each, i.e. the machine without competing load) and
    fitting ``t = a + b · samples``.
    """
    if not _COST:
        from ..geometry.parametric import ParametricSurface

        def wavy(u, v):
            u, v = np.broadcast_arrays(u, v)
            return np.stack([0.1 * np.sin(3 * u) * np.cos(2 * v), v, u], axis=-1)

        fl = RadialFlattener(ParametricSurface(wavy, (-1.0, 1.0), (-1.0, 1.0)), (0.02, 0.02))
        pts = []
        for dth in (6.0, 0.5):
            fl((0.0, 0.0), dth)  # compile / warm up
            times = []
            for _ in range(7):
                t0 = time.perf_counter()
                flat = fl((0.0, 0.0), dth)
                times.append(time.perf_counter() - t0)
            pts.append((flat.n_vertices, min(times)))
        (n1, t1), (n2, t2) = pts
        b = max((t2 - t1) / (n2 - n1), 1e-12)
        _COST["a"], _COST["b"] = max(t1 - b * n1, 0.0), b
    return _COST["a"], _COST["b"]


def coarse_steps(surface, budget_ms, *, steps=None, focus=None) -> CoarseSteps:
    """Coarse radial flattening resolution for a frame of ``budget_ms`` (methods §4.8).

    The thesis rule (§5.5): the cost of radial flattening is proportional to the number
    of planes (``360 / dtheta``) times the samples per plane (``∝ 1 / step``). Starting from
    full quality (``dtheta = 0.5°`` at ``steps``), ``dtheta`` grows first, up to 6°; if
    that is still over budget, the mesh steps grow by the remaining factor. The cost per
    ray sample is measured on this machine once (:func:`measured_cost`); the samples per
    ray of this surface by one trace at 30°.

    Parameters
    ----------
    surface : Surface
    budget_ms : float
        Time allowed for one flattening, milliseconds (e.g. 1000 / frame rate).
    steps : (float, float), optional
        Full-quality mesh steps (default as :func:`flatten_radial`).
    focus : (float, float), optional
        Where to probe the samples per ray; default the centre of the parameter range.

    Returns
    -------
    CoarseSteps
        If even full quality fits, ``steps``/``dtheta`` are the full ones. When the budget
        is below the per-call overhead the coarsest resolution (6°, steps at most a
        quarter of the ranges) is returned with its predicted time above the budget.
    """
    budget = as_positive(budget_ms, "budget_ms") * 1e-3
    fl = _cached_flattener(surface, steps)
    probe = fl(default_focus(surface, focus), 30.0)
    per_ray = max((probe.n_vertices - 1) / 12.0, 1.0)
    a, b = measured_cost()

    def predict(dth, factor):
        return a + b * (360.0 / dth) * per_ray / factor

    full = predict(FULL_DTHETA, 1.0)
    full_steps = tuple(fl.steps)
    if full <= budget:
        return CoarseSteps(full_steps, FULL_DTHETA, 1e3 * full, full_steps, 1e3 * full)
    work = max(budget - a, 1e-12)
    dth = min(FULL_DTHETA * (full - a) / work, MAX_COARSE_DTHETA)
    factor = 1.0
    if predict(dth, 1.0) > budget:
        factor = (predict(dth, 1.0) - a) / work
    du_max = 0.25 * (surface.u_range[1] - surface.u_range[0])
    dv_max = 0.25 * (surface.v_range[1] - surface.v_range[0])
    cs = (min(full_steps[0] * factor, du_max), min(full_steps[1] * factor, dv_max))
    factor = min(cs[0] / full_steps[0], cs[1] / full_steps[1])
    return CoarseSteps(cs, float(dth), 1e3 * predict(dth, factor), full_steps, 1e3 * full)


# ---- helpers --------------------------------------------------------------------------------
_CACHE: list[tuple[weakref.ref, tuple | None, RadialFlattener]] = []
_CACHE_SIZE = 4


def _cached_flattener(surface, steps) -> RadialFlattener:
    key = None if steps is None else _as_steps(steps)
    for ref, k, fl in _CACHE:
        if ref() is surface and k == key:
            return fl
    fl = RadialFlattener(surface, key)
    try:
        ref = weakref.ref(surface)
    except TypeError:
        return fl
    _CACHE[:] = [e for e in _CACHE if e[0]() is not None][-(_CACHE_SIZE - 1) :]
    _CACHE.append((ref, key, fl))
    return fl
