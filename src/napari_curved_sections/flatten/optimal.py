"""Optimal plane orientation for parallel-planes flattening (methods §4.5, thesis §6.2–6.3).

Two objectives. ``"distortion"`` (the default, issue 14) measures: the ``N_p`` whose
flattening at the focus has the least area-weighted mean distortion ``D``, searched from
the heuristic's eigenvectors (see ``_plane_search``); the heuristic's plane is one of the
candidates, so the result is never worse than it. ``"curvedness"`` is the thesis's
heuristic alone, below — a proxy for ``D`` that on symmetric surfaces (equal smallest
eigenvalues) can land on the worst φ.

The heuristic: minimizing ``F = Σ p_i² (N_p · N_i)²`` over unit ``N_p`` (the squared
geodesic curvature bound of the sections, summed over surface samples) is a principal
component problem:
``N_p`` is the eigenvector of ``AᵀA`` (rows of ``A``: ``p_i N_i``) with the smallest
eigenvalue. ``p_i`` is the curvedness ``sqrt(k1² + k2²)`` (or 1 without weighting).

Deliberate refinement: each sample also carries the surface area it represents
(``area_weighted=True``), so ``F`` approximates ``∫ p² (N_p·N)² dA`` and does not depend on
how densely the parameterization is sampled where (the thesis sums plain samples; pass
``area_weighted=False`` for that).
"""

from __future__ import annotations

import numpy as np

from .._validation import in_range
from ..geometry.mesh_surface import MeshSurface
from ..geometry.polygons import as_polygon, points_in_polygon
from . import _kernels
from ._plane_search import Objective, measured_normal
from .focus import default_focus
from .plane import OptimalPlane, plane_basis
from .samples import as_samples

# Total weight below this fraction of the unweighted total: the surface is (numerically)
# flat everywhere and curvedness weights carry no information — unit weights are used.
_FLAT = 1e-12


def optimal_plane(
    surface,
    *,
    objective: str = "distortion",
    focus=None,
    roi=None,
    weighted: bool = True,
    steps=None,
    area_weighted: bool = True,
) -> OptimalPlane:
    """Plane normal for parallel-planes flattening: least measured distortion, or the thesis's.

    Parameters
    ----------
    surface : Surface or SurfaceSamples
        Pass the :class:`SurfaceSamples` the UI keeps to reuse cached normals and
        curvedness (the heuristic is then a 3 × 3 accumulation, well under a millisecond).
    objective : {"distortion", "curvedness"}, default "distortion"
        ``"distortion"``: the ``N_p`` minimizing the measured area-weighted mean ``D`` of
        :func:`flatten_parallel` at ``focus`` (over the ROI's faces when ``roi`` is given),
        searched from the heuristic's eigenvectors on coarse grids first and the full
        ``steps`` last; never worse than the heuristic's plane, which is a candidate (with a
        ROI, so are the whole surface's heuristic and measured planes).
        ``"curvedness"``: the thesis's heuristic, the smallest eigenvector of the
        curvedness-weighted normals (methods §4.5).
    focus : (float, float), optional
        ``(u, v)`` where the distortion is measured (``"distortion"`` only). Default: the
        ROI's area centroid, else the centre of the parameter rectangle.
    roi : array_like, shape (m, 2), optional
        Closed polygon in ``(u, v)`` (``m >= 3``, last vertex joined to the first): only
        samples (for the heuristic) and faces (for the distortion) inside count. From a
        polygon drawn on a flat view, get it with :func:`roi_to_uv`.
    weighted : bool, default True
        Weight normals by curvedness (thesis §6.4.1); False gives unit weights.
    steps : (float, float), optional
        Sampling steps ``(du, dv)`` when ``surface`` is a Surface (default
        :func:`default_steps`).
    area_weighted : bool, default True
        Weight each sample by its surface area (see module notes).

    Returns
    -------
    OptimalPlane

    Raises
    ------
    ValueError
        For an unknown objective, a focus outside the parameter range, a malformed or
        degenerate ROI, or one that holds no sample.
    """
    if objective not in ("distortion", "curvedness"):
        raise ValueError(f'objective must be "distortion" or "curvedness", got {objective!r}')
    if isinstance(surface, MeshSurface):  # the heuristic over the faces (methods §10.2)
        from .mesh import mesh_optimal_plane

        return mesh_optimal_plane(surface, weighted=weighted)
    samples = as_samples(surface, steps)
    plane = _heuristic(samples, roi, weighted, area_weighted)
    plane.info["objective"] = objective
    plane.info["evaluations"] = 0
    if objective == "curvedness":
        return plane
    if focus is not None:
        plane.focus = _check_focus(samples.surface, focus)
    seeds = ()
    if plane.roi is not None:  # the whole surface's planes are candidates for the ROI too
        whole = optimal_plane(samples, weighted=weighted, area_weighted=area_weighted)
        seeds = (whole.info["heuristic_normal"], whole.normal)
    search = Objective(samples, plane.focus, plane.roi)
    normal, mean, info = measured_normal(search, plane.eigenvectors, seeds)
    if plane.roi is not None:  # the whole surface's search counts too
        info["evaluations"] += whole.info["evaluations"]
    plane.info.update(info, heuristic_normal=plane.normal)
    plane.normal = normal
    plane.mean_distortion = mean
    return plane


def _heuristic(samples, roi, weighted: bool, area_weighted: bool) -> OptimalPlane:
    """The thesis's plane: smallest eigenvector of the weighted normals' ``AᵀA``."""
    normals = samples.normals.reshape(-1, 3)
    base = np.sqrt(samples.area_weights.reshape(-1)) if area_weighted else None
    n_all = len(normals)
    if base is None:
        base = np.ones(n_all)
    mask = np.ones(n_all, dtype=bool)
    if getattr(samples.surface, "masked", False):  # samples over holes carry no information
        mask &= samples.surface.mask(samples.u[:, None], samples.v[None, :]).reshape(-1)
    poly = None
    if roi is not None:
        poly = as_polygon(roi)
    focus = default_focus(samples.surface, roi=poly)  # "no area" before "no sample"
    if poly is not None:
        uv = np.stack(np.broadcast_arrays(samples.u[:, None], samples.v[None, :]), -1)
        mask = points_in_polygon(uv.reshape(-1, 2), poly)
        if not mask.any():
            raise ValueError(
                "the region of interest contains no surface sample; draw a larger region "
                "or use finer steps"
            )
    use_weights = bool(weighted)
    fallback = False
    ata = np.empty((3, 3))
    if use_weights:
        w = base * samples.curvedness.reshape(-1)
        _kernels.weighted_normal_moments(normals, w, mask, ata)
        ref = float((base[mask] ** 2).sum())
        if np.trace(ata) <= _FLAT * max(ref, 1e-300):
            use_weights, fallback = False, True
    if not use_weights:
        _kernels.weighted_normal_moments(normals, base, mask, ata)
    lam, vec = plane_basis(ata)
    return OptimalPlane(
        normal=vec[0].copy(),
        eigenvalues=lam,
        eigenvectors=vec,
        focus=(float(focus[0]), float(focus[1])),
        weighted=use_weights,
        n_samples=int(mask.sum()),
        roi=poly,
        info={
            "area_weighted": bool(area_weighted),
            "steps": samples.steps,
            "weight_fallback": fallback,
        },
    )


def _check_focus(surface, focus) -> tuple[float, float]:
    try:
        f = np.asarray(focus, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"focus must be (u, v) surface parameters, got {focus!r}") from None
    if f.shape != (2,):
        raise ValueError(f"focus must be (u, v) surface parameters, got shape {f.shape}")
    u0 = float(in_range(f[0], *surface.u_range, "focus u"))
    v0 = float(in_range(f[1], *surface.v_range, "focus v"))
    return u0, v0
