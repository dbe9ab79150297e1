"""Exact unrolling of a ruled (generalized cylinder) surface (methods §2, corrected).

``σ(t, v) = α(t) + v·p`` is developable: with ``α_⊥`` the projection of the directrix
onto the plane ⟂ ``p``, the flat map is ``x = arc length of α_⊥``, ``y = v + α(t)·p``.
On the sampled mesh the arc length is the polyline length of the projected samples, so
every triangle (and every pair of points) keeps its 3D metric to rounding error: the map
is an isometry of the piecewise-planar mesh. Flat coordinates are ``xy = (x, y)``.
"""

from __future__ import annotations

import numpy as np

from .._budget import MESH_BYTES_PER_VERTEX, check_output_size
from ..geometry.grids import grid_faces
from ..geometry.ruled import RuledSurface
from .flatmesh import FlatMesh

# Default t step: the directrix polyline's triangle heights stay below this fraction of the
# curve length (so the sampled surface is faithful to 1e-3 of its size).
_FAITHFUL = 1e-3
# Rows across the width are capped (they do not change the geometry, rulings are straight).
_MAX_ROWS = 1024


def flatten_ruled(ruled: RuledSurface, *, step: float | None = None) -> FlatMesh:
    """Unroll a ruled surface isometrically.

    Parameters
    ----------
    ruled : RuledSurface
    step : float, optional
        Parameter step in ``t ∈ [0, 1]`` along the directrix. Default: the largest
        halving step for which every three consecutive directrix samples form a triangle
        of height below ``1e-3 ×`` the curve length (``ruled.optimal_steps``).

    Returns
    -------
    FlatMesh
        ``method="ruled"``. Vertex ``i * nv + k`` is ``σ(t_i, v_k)``; the ``v`` samples are
        symmetric about the directrix (``v = 0`` is a row) with about the same world
        spacing as the directrix samples. ``lines`` are the rulings (one vertex column per
        ``t_i``), ``reference`` the directrix row; ``focus`` is ``(0.5, 0)`` (mid-curve).
        Every face has distortion ``D = 1`` to rounding error.

    Raises
    ------
    ValueError
        If ``ruled`` is not a :class:`RuledSurface` or ``step`` is not in ``(0, 1]``.
    """
    if not isinstance(ruled, RuledSurface):
        raise ValueError(
            f"flatten_ruled needs a RuledSurface, got {type(ruled).__name__}; use "
            "flatten_parallel for other surfaces"
        )
    if step is None:
        step = ruled.optimal_steps(_FAITHFUL * ruled.curve.length)[0]
    try:
        step = float(step)
    except (TypeError, ValueError):
        raise ValueError(f"step must be a number in (0, 1], got {step!r}") from None
    if not (np.isfinite(step) and 0 < step <= 1):
        raise ValueError(f"step must be a number in (0, 1] (a fraction of t), got {step!r}")
    nt = max(int(np.ceil(1.0 / step - 1e-9)), 1)
    if nt > 1_000_000:
        raise ValueError(f"step {step:g} gives {nt} intervals; use a larger step")
    t = np.linspace(0.0, 1.0, nt + 1)
    alpha = ruled.curve(t)  # (nt+1, 3)
    p = ruled.ruling
    chord = ruled.curve.length / nt
    half = max(int(np.ceil(0.5 * ruled.width / max(chord, 1e-300))), 1)
    half = min(half, _MAX_ROWS // 2)
    check_output_size(
        float(nt + 1) * (2 * half + 1) * MESH_BYTES_PER_VERTEX,
        "step",
        step,
        "the ruled flat mesh",
        exponent=-1,
    )
    v = np.linspace(-0.5 * ruled.width, 0.5 * ruled.width, 2 * half + 1)
    v[half] = 0.0

    height = alpha @ p  # α(t)·p
    perp = alpha - height[:, None] * p  # α_⊥
    x = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(perp, axis=0), axis=1))])
    nv = len(v)
    xy = np.empty((nt + 1, nv, 2))
    xy[..., 0] = x[:, None]
    xy[..., 1] = v[None, :] + height[:, None]
    xyz = alpha[:, None, :] + v[None, :, None] * p
    uv = np.stack(np.broadcast_arrays(t[:, None], v[None, :]), axis=-1)
    ids = np.arange((nt + 1) * nv).reshape(nt + 1, nv)
    mid = int(np.argmin(np.abs(t - 0.5)))
    return FlatMesh(
        xy=xy.reshape(-1, 2),
        xyz=xyz.reshape(-1, 3),
        uv=uv.reshape(-1, 2),
        faces=grid_faces(nt + 1, nv),
        method="ruled",
        focus=(float(t[mid]), 0.0),
        focus_xy=xy[mid, half].copy(),
        normal=p.copy(),
        lines=[ids[i] for i in range(nt + 1)],
        reference=ids[:, half].copy(),
        info={"step": step, "n_t": nt + 1, "n_v": nv, "ruling": p.copy()},
    )
