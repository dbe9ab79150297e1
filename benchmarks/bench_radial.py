"""Radial planes flattening vs libigl's LSCM on the same meshes (methods §4.3, issue 3).

Run: ``python -m benchmarks radial`` (``--quick`` for smaller sizes, fewer repeats).

* Coons surfaces through six wavy marker curves at three mesh sizes (about 5k, 20k and
  80k triangles; quick: 2k, 5k, 20k): the median time of one radial flattening at
  ``dtheta = 0.5°`` from a prebuilt :class:`RadialFlattener` (the interactive case: the
  mesh and its adjacency exist, the focus moved), against one LSCM solve on the same
  grid mesh (two boundary vertices pinned).
* Distortion ``D`` (methods §4.4, 3D-area weighted mean) of both, over the whole surface
  and over a geodesic disc around the focus of radius a quarter of the surface size
  (the larger mean isocurve length; geodesic distance = Dijkstra on the mesh edges).
  LSCM is conformal only up to scale, so its flat result is scaled by the best global
  factor ``sqrt(3D area / flat area)`` before measuring ``D``; for the disc it is shown
  both as part of the whole-surface solve and solved on the disc alone (its own scale).
* The unit hemisphere as a reference point (ours: ``π²/8 = 1.2337`` exactly in the limit),
  with the same discs (size = π, the meridian length).
* Disc rows repeat our whole-surface time; their peer time is LSCM on the disc alone.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from benchmarks._harness import Row, median_time
from benchmarks._surfaces import hemisphere, wavy_coons
from napari_curved_sections import (
    FlatMesh,
    SurfaceSamples,
    distortion,
    flatten_parallel,
    optimal_plane,
)
from napari_curved_sections.flatten import RadialFlattener
from napari_curved_sections.flatten.samples import default_steps

try:
    import igl
except ImportError:  # benchmark-only extra ``bench``
    igl = None


def lscm(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """libigl LSCM with two far-apart boundary vertices pinned, returns (V, 2)."""
    bnd = igl.boundary_loop(faces)
    b = np.array([bnd[0], bnd[len(bnd) // 2]], dtype=np.int64)
    bc = np.array([[0.0, 0.0], [1.0, 0.0]])
    return igl.lscm(vertices, faces, b, bc)[0]


def weld(vertices, uv, faces):
    """Merge coincident vertices (a pole row) and drop the faces that collapse (for LSCM)."""
    key = np.round(vertices / (1e-9 * np.ptp(vertices, axis=0).max()))
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    f = inverse.ravel()[faces]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return vertices[first], uv[first], f[ok]


def scaled_flat(xy, vertices, uv, faces) -> FlatMesh:
    """A FlatMesh of a conformal result scaled by ``sqrt(3D area / flat area)``."""
    raw = FlatMesh(xy=xy, xyz=vertices, uv=uv, faces=faces)
    scale = np.sqrt(raw.areas_3d().sum() / np.abs(raw.signed_areas()).sum())
    return FlatMesh(xy=xy * scale, xyz=vertices, uv=uv, faces=faces, method="lscm")


def geodesic_from(vertices, faces, source: int) -> np.ndarray:
    """Dijkstra distances along mesh edges from vertex ``source`` (V,)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    n = len(vertices)
    graph = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    return dijkstra(graph, directed=False, indices=source)


def surface_size(surface) -> float:
    """The larger mean 3D length of the u- and v-isocurves."""
    (u0, u1), (v0, v1) = surface.u_range, surface.v_range
    s, p = np.linspace(0, 1, 129), np.linspace(0, 1, 5)
    a = surface(u0 + (u1 - u0) * s[:, None], v0 + (v1 - v0) * p[None, :])
    b = surface(u0 + (u1 - u0) * p[:, None], v0 + (v1 - v0) * s[None, :])
    lu = np.linalg.norm(np.diff(a, axis=0), axis=-1).sum(0).mean()
    lv = np.linalg.norm(np.diff(b, axis=1), axis=-1).sum(1).mean()
    return float(max(lu, lv))


def _compare(label, surface, n_tri, focus, repeat, rows, *, disc=True):
    fl = RadialFlattener(surface, default_steps(surface, n_tri))
    flat = fl(focus, 0.5)
    # the interactive case: the focus moves a little between calls
    du = 1e-3 * (surface.u_range[1] - surface.u_range[0])
    moves = iter(np.tile(np.arange(8), repeat + 2))
    ours_t = median_time(
        lambda: fl((focus[0] + du * next(moves), focus[1]), 0.5), repeat=repeat, warmup=2
    )
    d_ours = distortion(flat)
    note = f"{fl.n_triangles} mesh tri; D ours {d_ours.mean:.4f}"
    peer_t, d_l = None, None
    verts, uv, faces = weld(fl.vertices, fl.uv, fl.faces)
    if igl is not None:
        peer_t = median_time(lambda: lscm(verts, faces), repeat=max(repeat // 3, 2))
        lflat = scaled_flat(lscm(verts, faces), verts, uv, faces)
        d_l = distortion(lflat)
        note += f" / LSCM(scaled) {d_l.mean:.4f}"
    else:
        note += " / LSCM n/a"
    rows.append(Row(f"radial {label} dθ=0.5° whole", ours_t, "igl.lscm (same mesh)", peer_t, note))
    if not disc:
        return
    for frac in (0.25, 0.125):
        _disc(label, surface, frac, fl, flat, d_ours, d_l, verts, uv, faces, ours_t, repeat, rows)


def _disc(label, surface, frac, fl, flat, d_ours, d_l, verts, uv, faces, ours_t, repeat, rows):
    radius = frac * surface_size(surface)
    src = int(cKDTree(verts).query(flat.info["focus_xyz"])[1])
    geo = geodesic_from(verts, faces, src)
    cent = flat.xyz[flat.faces].mean(axis=1)
    ours_in = geo[cKDTree(verts).query(cent)[1]] <= radius
    d_ours_disc = d_ours.region(ours_in)
    note = f"r={radius:.1f}; D ours {d_ours_disc:.4f}"
    sub_t = None
    if igl is not None:
        grid_in = geo[faces].mean(axis=1) <= radius
        note += f" / LSCM whole {d_l.region(grid_in):.4f}"
        sub_faces = faces[grid_in]
        keep = np.unique(sub_faces)
        remap = -np.ones(len(verts), dtype=np.int64)
        remap[keep] = np.arange(len(keep))
        sf, sv, su = remap[sub_faces], verts[keep], uv[keep]
        sub_t = median_time(lambda: lscm(sv, sf), repeat=max(repeat // 3, 2))
        d_sub = distortion(scaled_flat(lscm(sv, sf), sv, su, sf)).mean
        note += f" / LSCM on disc {d_sub:.4f}"
    rows.append(Row(f"radial {label} disc {frac:g}·size", ours_t, "igl.lscm (disc)", sub_t, note))


def run(quick: bool) -> list[Row]:
    rows: list[Row] = []
    repeat = 5 if quick else 15
    coons = wavy_coons()
    focus = (0.5, 0.5 * sum(coons.v_range))
    sizes = (2_000, 5_000, 20_000) if quick else (5_000, 20_000, 80_000)
    for n in sizes:
        _compare(f"Coons {n // 1000}k", coons, n, focus, repeat, rows, disc=n == 20_000)
    _compare("hemisphere 20k", hemisphere(), 20_000, (0.0, 0.0), repeat, rows)
    _compare_parallel("Coons 20k", coons, 20_000, focus, repeat, rows)
    _compare_parallel("hemisphere 20k", hemisphere(), 20_000, (0.0, 0.0), repeat, rows)
    return rows


def _compare_parallel(label, surface, n_tri, focus, repeat, rows):
    """Optimal parallel planes against LSCM on the same parameter grid's mesh."""
    samples = SurfaceSamples(surface, default_steps(surface, n_tri))
    plane = optimal_plane(samples)
    flat = flatten_parallel(samples, focus, normal=plane)
    ours_t = median_time(lambda: flatten_parallel(samples, focus, normal=plane), repeat=repeat)
    verts, faces, uv = surface.mesh_from_grid(samples.u, samples.v)
    verts, uv, faces = weld(verts, uv, faces)
    d_ours = distortion(flat)
    radius = 0.25 * surface_size(surface)
    focus_xyz = surface(*focus)
    tree = cKDTree(verts)
    geo = geodesic_from(verts, faces, int(tree.query(focus_xyz)[1]))
    ours_disc = d_ours.region(geo[tree.query(flat.xyz[flat.faces].mean(axis=1))[1]] <= radius)
    note = f"{len(faces)} mesh tri; D whole {d_ours.mean:.4f}, disc r={radius:.1f} {ours_disc:.4f}"
    peer_t = None
    if igl is not None:
        peer_t = median_time(lambda: lscm(verts, faces), repeat=max(repeat // 3, 2))
        d_l = distortion(scaled_flat(lscm(verts, faces), verts, uv, faces))
        disc_l = d_l.region(geo[faces].mean(axis=1) <= radius)
        note += f" / LSCM whole {d_l.mean:.4f}, disc {disc_l:.4f}"
    rows.append(
        Row(f"parallel {label} (cached samples)", ours_t, "igl.lscm (same grid)", peer_t, note)
    )
