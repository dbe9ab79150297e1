"""Bennis et al. (1991) flattening, the baseline of thesis §6.4.2 (methods §4.7).

The reference isoparametric curve ``C_{u0} = {u = u_0}`` (running along v) is flattened
with arc length and geodesic curvature preservation (§4.1). Every transversal curve
``C_{v_j} = {v = v_j}`` is then marched from its reference point towards both ends of u:
the first segment keeps its crossing angle with the reference curve (measured in the
tangent plane), every further one its geodesic turning angle, each its chord length. No
cuts, no relaxation: where unfolded transversals cross, triangles flip — they are
reported (``FlatMesh.flipped``, ``info["n_flipped"]``), not hidden. It exists to be
compared against, not as a user default. Flat frame: focus at the origin, reference
leaving it along ``+xy[:, 0]``.
"""

from __future__ import annotations

import numpy as np

from . import _kernels
from ._holes import drop_holes
from .flatmesh import FlatMesh
from .parallel import _check_focus
from .samples import as_samples


def flatten_bennis(surface, focus, *, steps=None) -> FlatMesh:
    """Flatten a surface with the Bennis et al. isoparametric marching (no relaxation).

    Parameters
    ----------
    surface : Surface or SurfaceSamples
    focus : (float, float)
        ``(u_0, v_0)``: the reference curve is ``u = u_0``; the focus is its flat origin.
    steps : (float, float), optional
        Parameter steps ``(du, dv)``; default :func:`default_steps` (about 20,000
        triangles). Ignored (must be None) with :class:`SurfaceSamples`.

    Returns
    -------
    FlatMesh
        ``method="bennis"``; every grid sample is a vertex (vertex ``i * nv + j`` at
        ``(u_i, v_j)``); ``lines`` are the transversal curves (chord lengths exact),
        ``reference`` the reference curve. ``info``: ``steps``, ``n_flipped``.

    Raises
    ------
    ValueError
        Focus outside the parameter range or non-finite.
    """
    samples = as_samples(surface, steps)
    u0, v0 = _check_focus(samples.surface, focus)
    u, v, points, normals, iu, iv = samples.with_focus(u0, v0)
    nu, nv = len(u), len(v)
    ref = np.ascontiguousarray(points[iu])
    ref_n = np.ascontiguousarray(normals[iu])
    ref_xy = np.empty((nv, 2))
    _kernels.flatten_polyline(ref, ref_n, 0.0, 0.0, 0.0, ref[1] - ref[0], ref_xy)
    # reference direction at each sample: the chord through its neighbours (one-sided at
    # the ends), in 3D and in the flat plane
    lo = np.maximum(np.arange(nv) - 1, 0)
    hi = np.minimum(np.arange(nv) + 1, nv - 1)
    dir3 = np.ascontiguousarray(ref[hi] - ref[lo])
    dir2 = ref_xy[hi] - ref_xy[lo]
    heading = np.arctan2(dir2[:, 1], dir2[:, 0])
    xy = np.empty((nu, nv, 2))
    _kernels.bennis_layout(points, normals, iu, ref_xy, dir3, heading, xy)
    xy -= ref_xy[iv]
    xyz = points.reshape(-1, 3)
    index = np.arange(nu * nv).reshape(nu, nv)
    valid = np.ones((nu, nv), dtype=np.uint8)
    faces = np.empty((2 * (nu - 1) * (nv - 1), 3), dtype=np.int64)
    n_faces = _kernels.quad_faces(xyz, index, valid, False, faces)
    uv = np.stack(np.broadcast_arrays(u[:, None], v[None, :]), axis=-1).reshape(-1, 2)
    flat = FlatMesh(
        xy=xy.reshape(-1, 2),
        xyz=xyz,
        uv=uv,
        faces=faces[:n_faces],
        method="bennis",
        focus=(u0, v0),
        focus_xy=np.zeros(2),
        lines=[index[:, j].copy() for j in range(nv)],
        reference=index[iu].copy(),
        info={"steps": samples.steps},
    )
    flat.info["n_flipped"] = int(_kernels.count_flipped(flat.xy, flat.faces, 1e-14))
    return drop_holes(flat, samples.surface)
