"""Parallel planes, optimal plane, Bennis and ruled flattening (methods §4.2–4.7, issue 3).

Run: ``python -m benchmarks flatten`` (``--quick``: smaller sizes, fewer repeats).

* A Coons surface through six wavy marker curves at three mesh sizes (about 5k, 20k and
  80k triangles; quick: 2k, 5k, 20k), optimal plane, focus near the centre:
  - ``parallel one-shot``: ``flatten_parallel(surface, focus, normal=plane, steps=...)``,
    sampling the surface included;
  - ``parallel drag``: the interactive case, a :class:`SurfaceSamples` kept by the UI and a
    focus that moves off the grid every call (one sample row and column re-evaluated);
  - peer: the *same* algorithm with every numba kernel replaced by its pure-Python
    ``py_func`` (same code, interpreted), measured in the same run.
* ``parallel drag`` vs libigl LSCM on the same grid mesh (two boundary vertices pinned).
* ``heuristic plane``: ``optimal_plane(objective="curvedness")`` from cached samples (the UI
  keeps them) vs numpy's SVD of ``A`` built from the same cached arrays; and from a
  ``Surface`` (sampling, normals and curvedness included, ~10k samples) vs the pre-issue-14
  path — scipy ``CubicSpline`` calls on the broadcast grid and numpy curvature, replicated
  here as the peer.
* ``measured plane`` (the default objective): the search vs one flattening with a given
  plane on the same samples (issue 14: at most 25 of those).
* Bennis (numba vs its pure-Python kernels) and the exact ruled unroll (no peer).
* Distortion notes: the unit hemisphere (sinusoidal figure 1.2290), the thesis
  Table 6-1 surfaces (our definitions, see ``tests/flatten/_flatten_surfaces.py``) and an
  ROI on the mix surface (ROI and whole-surface mean D before and after).
* Distortion table (issue 14): mean D with the heuristic plane, the measured plane, Bennis
  and libigl LSCM (conformal, scaled to the 3D area) on the hemisphere, bump, saddle, mix,
  the phantom's chest wall (Coons through ``coons_1..4``) and three ROIs (D over the ROI's
  faces; LSCM of the ROI's own sub-mesh); ``cover``: flattened 3D area / surface area.
"""

from __future__ import annotations

import contextlib
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks._harness import Row, median_time
from benchmarks._surfaces import hemisphere, wavy_coons
from benchmarks.bench_radial import igl, lscm, scaled_flat, weld
from napari_curved_sections import (
    CoonsSurface,
    FlatMesh,
    RuledSurface,
    SurfaceSamples,
    distortion,
    flatten_bennis,
    flatten_parallel,
    flatten_radial,
    flatten_roi,
    flatten_ruled,
    optimal_plane,
)
from napari_curved_sections.flatten import _kernels, roi_face_mask
from napari_curved_sections.flatten.radial import FULL_DTHETA, MAX_COARSE_DTHETA
from napari_curved_sections.flatten.samples import _trapezoid, default_steps
from napari_curved_sections.geometry._kernels import coons_combine
from napari_curved_sections.geometry.polygons import points_in_polygon
from napari_curved_sections.geometry.surface import curvature_from_derivatives
from napari_curved_sections.sample_data.phantom import example_curves


@contextlib.contextmanager
def pure_python():
    """Replace every numba kernel of ``flatten._kernels`` by its interpreted ``py_func``."""
    saved = {}
    for name in dir(_kernels):
        obj = getattr(_kernels, name)
        if hasattr(obj, "py_func"):
            saved[name] = obj
            setattr(_kernels, name, obj.py_func)
    try:
        yield
    finally:
        for name, obj in saved.items():
            setattr(_kernels, name, obj)


def _moving_focus(surface, k: int) -> tuple[float, float]:
    (u0, u1), (v0, v1) = surface.u_range, surface.v_range
    f = 0.5 + 0.1 * np.sin(0.7 * k + 0.3)
    g = 0.5 + 0.1 * np.cos(0.9 * k)
    return u0 + f * (u1 - u0), v0 + g * (v1 - v0)


def run(quick: bool) -> list[Row]:
    rows: list[Row] = []
    repeat = 5 if quick else 11
    peer_repeat = 1 if quick else 3
    surface = wavy_coons()
    sizes = (2_000, 5_000, 20_000) if quick else (5_000, 20_000, 80_000)
    for n_tri in sizes:
        steps = default_steps(surface, n_tri)
        samples = SurfaceSamples(surface, steps)
        plane = optimal_plane(samples)
        focus = _moving_focus(surface, 0)
        flat = flatten_parallel(surface, focus, normal=plane, steps=steps)  # compile, warm
        tag = f"{flat.n_faces} tri"

        def one_shot(steps=steps, plane=plane, focus=focus):
            return flatten_parallel(surface, focus, normal=plane, steps=steps)

        counter = iter(range(10**9))

        def drag(samples=samples, plane=plane, counter=counter):
            return flatten_parallel(samples, _moving_focus(surface, next(counter)), normal=plane)

        ours_shot = median_time(one_shot, repeat=repeat)
        ours_drag = median_time(drag, repeat=repeat)
        with pure_python():
            peer_shot = median_time(one_shot, repeat=peer_repeat, warmup=0)
            peer_drag = median_time(drag, repeat=peer_repeat, warmup=0)
        d = distortion(flat)
        rows.append(
            Row(
                f"parallel one-shot ({tag})",
                ours_shot,
                "same algorithm, pure Python",
                peer_shot,
                f"D mean {d.mean:.4f}, flipped {flat.info['n_flipped']}",
            )
        )
        rows.append(
            Row(
                f"parallel drag, cached samples ({tag})",
                ours_drag,
                "same algorithm, pure Python",
                peer_drag,
                "focus off-grid each call",
            )
        )
        n_pts = samples.points.shape[0] * samples.points.shape[1]
        rows.append(
            Row(
                f"heuristic plane, cached ({n_pts} pts)",
                median_time(lambda s=samples: optimal_plane(s, **_HEURISTIC), repeat=repeat),
                "numpy SVD of A (cached arrays)",
                median_time(lambda s=samples: _svd_plane(s), repeat=repeat),
                "",
            )
        )
        if n_tri == sizes[1]:
            rows.extend(_speed_rows(surface, samples, steps, plane, focus, tag, n_pts, repeat))
            bennis = lambda s=samples, f=focus: flatten_bennis(s, f)  # noqa: E731
            ours_b = median_time(bennis, repeat=repeat)
            with pure_python():
                peer_b = median_time(bennis, repeat=peer_repeat, warmup=0)
            rows.append(Row(f"bennis, cached samples ({tag})", ours_b, "pure Python", peer_b))

    t = np.linspace(0, 3, 12)
    ruled = RuledSurface(np.stack([5 * t, 20 * np.sin(t), 20 * np.cos(t)], 1), 30.0, theta=20)
    flat_r = flatten_ruled(ruled)
    rows.append(
        Row(
            f"ruled unroll, default step ({flat_r.n_faces} tri)",
            median_time(lambda: flatten_ruled(ruled), repeat=repeat),
            "-",
            None,
            f"max |D - 1| = {np.abs(distortion(flat_r).per_face - 1).max():.1e}",
        )
    )
    rows.extend(_distortion_rows(quick))
    return rows


_HEURISTIC = {"objective": "curvedness"}


def _speed_rows(surface, samples, steps, plane, focus, tag, n_pts, repeat) -> list[Row]:
    """Issue 14: the drag path vs LSCM, the heuristic from a Surface vs the pre-issue path,
    the measured search vs one flattening — all on the same ~20k-triangle samples."""
    rows = []
    drag = median_time(lambda: flatten_parallel(samples, focus, normal=plane), repeat=repeat)
    if igl is not None:
        verts, faces, _ = surface.mesh_from_grid(samples.u, samples.v)
        peer = median_time(lambda: lscm(verts, faces), repeat=max(repeat // 3, 3))
        rows.append(Row(f"parallel, given plane ({tag})", drag, "igl.lscm (same grid mesh)", peer))
    fresh = median_time(
        lambda: optimal_plane(surface, steps=steps, **_HEURISTIC), repeat=max(repeat, 5)
    )
    old = median_time(lambda: _pre14_heuristic(surface, steps), repeat=max(repeat // 2, 3))
    new_n = optimal_plane(surface, steps=steps, **_HEURISTIC).normal
    same = abs(float(np.dot(new_n, _pre14_heuristic(surface, steps))))
    cpu_new = _least_cpu(lambda: optimal_plane(surface, steps=steps, **_HEURISTIC), 2 * repeat)
    cpu_old = _least_cpu(lambda: _pre14_heuristic(surface, steps), repeat)
    rows.append(
        Row(
            f"heuristic plane from a Surface ({n_pts} pts)",
            fresh,
            "pre-issue-14 path (scipy)",
            old,
            f"samples, normals, curvedness; least CPU time {cpu_new * 1e3:.2f} / "
            f"{cpu_old * 1e3:.2f} ms; |N·N_peer| = {same:.12f}",
        )
    )
    search = median_time(lambda: optimal_plane(samples, focus=focus), repeat=max(repeat // 2, 3))
    m = optimal_plane(samples, focus=focus)
    # on a shared machine wall time inflates the longer call more (it is preempted more
    # often): the least CPU time of each, same run, is the load-free ratio
    cpu_s = _least_cpu(lambda: optimal_plane(samples, focus=focus), repeat)
    cpu_d = _least_cpu(lambda: flatten_parallel(samples, focus, normal=plane), 3 * repeat)
    rows.append(
        Row(
            f"measured plane search ({tag})",
            search,
            "one flattening, given plane",
            drag,
            f"{search / drag:.1f}x one flattening (least CPU time: {cpu_s * 1e3:.1f} / "
            f"{cpu_d * 1e3:.2f} ms = {cpu_s / cpu_d:.1f}x), {m.info['evaluations']} "
            f"evaluations; D {m.info['heuristic_distortion']:.4f} -> {m.mean_distortion:.4f}",
        )
    )
    return rows


def _least_cpu(fn, repeat: int) -> float:
    """Least thread CPU time of ``fn()`` over ``repeat`` calls (after one warm-up call)."""
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t0)
    return best


def _pre14_coons(s: CoonsSurface, u, v, order):
    """``CoonsSurface._evaluate`` before issue 14: scipy spline calls and ``np.stack``."""
    shape = np.broadcast_shapes(u.shape, v.shape)
    uf, vf = u.ravel(), v.ravel()
    k, w = s.patch_of(vf)
    width = s.patch_knots[k + 1] - s.patch_knots[k]
    curve_d = np.stack(
        [
            np.stack([c._spline(uf * c.knots[-1], d) * c.knots[-1] ** d for c in s.curves])
            for d in range(3)
        ]
    )
    side_d = np.stack([np.stack([sd(vf, d) for sd in s.sides]) for d in range(3)])
    fu = np.stack(_pre14_blends(uf, 1.0))
    fw = np.stack(_pre14_blends(w, width))
    iu = np.broadcast_to(np.arange(uf.size).reshape(u.shape), shape).ravel()
    iv = np.broadcast_to(np.arange(vf.size).reshape(v.shape), shape).ravel()
    n_out = (1, 3, 6)[order]
    out = np.empty((n_out, iu.size, 3))
    coons_combine(curve_d, side_d, fu, fw, k, s._corners, iu, iv, n_out, out)
    return [o.reshape(shape + (3,)) for o in out]


def _pre14_blends(t, width):
    t2 = t * t
    f0 = 1.0 - 3.0 * t2 + 2.0 * t2 * t
    d1 = (-6.0 * t + 6.0 * t2) / width
    d2 = (-6.0 + 12.0 * t) / width**2
    return [np.stack([f0, 1.0 - f0]), np.stack([d1, -d1]), np.stack([d2, -d2])]


def _pre14_heuristic(s: CoonsSurface, steps) -> np.ndarray:
    """The heuristic plane from a Surface as computed before issue 14 (same formulas)."""
    u, v = s.grid(steps)
    _, pu, pv = _pre14_coons(s, u[:, None], v[None, :], 1)
    cross = np.cross(pu, pv)
    size = np.linalg.norm(cross, axis=-1)
    normals = cross / size[..., None]
    uu, vv = np.broadcast_arrays(u[:, None], v[None, :])
    d = _pre14_coons(s, uu, vv, 2)[1:]
    curved = np.nan_to_num(curvature_from_derivatives(*d).curvedness, nan=0.0)
    w = curved * np.sqrt(size * _trapezoid(u)[:, None] * _trapezoid(v)[None, :])
    a = (w[..., None] * normals).reshape(-1, 3)
    return np.linalg.eigh(a.T @ a)[1][:, 0]


def _svd_plane(samples: SurfaceSamples) -> np.ndarray:
    w = samples.curvedness * np.sqrt(samples.area_weights)
    a = (w[..., None] * samples.normals).reshape(-1, 3)
    return np.linalg.svd(a, full_matrices=False)[2][-1]


def _distortion_rows(quick: bool) -> list[Row]:
    rows = []
    hemi = hemisphere()
    n = 100 if quick else 200
    fl = flatten_parallel(hemi, (0.0, 0.0), normal=(1.0, 0.0, 0.0), steps=(np.pi / n,) * 2)
    d = distortion(fl)
    rows.append(
        Row(
            f"hemisphere sinusoidal ({fl.n_faces} tri)",
            median_time(
                lambda: flatten_parallel(
                    hemi, (0.0, 0.0), normal=(1.0, 0.0, 0.0), steps=(np.pi / n,) * 2
                ),
                repeat=3,
            ),
            "-",
            None,
            f"D mean {d.mean:.4f} (exact 1.2290), max {d.max:.4f} (exact 2.0570)",
        )
    )
    tests = Path(__file__).resolve().parents[1] / "tests" / "flatten"
    sys.path.insert(0, str(tests))
    try:
        import _flatten_surfaces as ts
    finally:
        sys.path.remove(str(tests))
    thesis = {"bump": (1.15, 1.149), "saddle": (1.1452, 1.117), "mix": (2.13, 1.324)}
    for name in ("bump", "saddle", "mix"):
        surf = getattr(ts, name)()
        samples = SurfaceSamples(surf)
        focus = ts.centre(surf)
        weighted = flatten_parallel(samples, focus, normal=optimal_plane(samples, **_HEURISTIC))
        unit = flatten_parallel(
            samples, focus, normal=optimal_plane(samples, weighted=False, **_HEURISTIC)
        )
        ben = flatten_bennis(samples, focus)
        ours_t = median_time(
            lambda s=samples, f=focus, w=weighted: flatten_parallel(s, f, normal=w.normal),
            repeat=3,
        )
        ben_t = median_time(lambda s=samples, f=focus: flatten_bennis(s, f), repeat=3)
        tb, tp = thesis[name]
        rows.append(
            Row(
                f"Table 6-1 {name} ({weighted.n_faces} tri)",
                ours_t,
                "flatten_bennis",
                ben_t,
                f"D parallel, heuristic {distortion(weighted).mean:.4f} (unit w. "
                f"{distortion(unit).mean:.4f}) vs Bennis {distortion(ben).mean:.4f} "
                f"[{ben.info['n_flipped']} flipped]; thesis {tp} vs {tb}",
            )
        )
    rows.extend(_table_rows(ts))
    rows.append(_radial_reference_row(ts))
    return rows


def chest_wall() -> CoonsSurface:
    """The demo's chest wall: the Coons surface through the phantom's ``coons_1..4``."""
    curves = example_curves()
    return CoonsSurface([curves[f"coons_{i}"] for i in range(1, 5)])


def _ellipse(c, a, b, n=48) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([c[0] + a * np.cos(t), c[1] + b * np.sin(t)], 1)


def _grid_mesh(samples: SurfaceSamples, roi=None):
    """The samples' grid mesh (poles welded), or its faces whose (u, v) centroid is in ``roi``."""
    verts, faces, uv = samples.surface.mesh_from_grid(samples.u, samples.v)
    if roi is not None:
        inside = points_in_polygon(uv[faces].mean(axis=1), roi)
        used, faces = np.unique(faces[inside], return_inverse=True)
        faces = faces.reshape(-1, 3)
        verts, uv = verts[used], uv[used]
    return weld(verts, uv, faces)


def _lscm_d(samples, roi=None) -> float:
    if igl is None:
        return float("nan")
    verts, uv, faces = _grid_mesh(samples, roi)
    return distortion(scaled_flat(lscm(verts, faces), verts, uv, faces)).mean


def _table_rows(ts) -> list[Row]:
    """Mean D: heuristic vs measured plane vs Bennis vs LSCM (issue 14's closing table)."""
    rows = []
    chest = chest_wall()
    cases = [
        ("hemisphere", ts.hemisphere(), None),
        ("bump", ts.bump(), None),
        ("saddle", ts.saddle(), None),
        ("mix", ts.mix(), None),
        ("chest wall", chest, None),
        ("ROI mix: bump half", ts.mix(), _ellipse((-45.0, 0.0), 45.0, 22.5)),
        ("ROI mix: saddle side", ts.mix(), _ellipse((50.0, 10.0), 25.0, 20.0)),
        ("ROI chest: right side", chest, _ellipse((0.28, 1.5), 0.22, 1.2)),
    ]
    for name, surf, roi in cases:
        samples = SurfaceSamples(surf)
        if roi is None:
            focus = ts.centre(surf)
            heur = optimal_plane(samples, **_HEURISTIC)
            meas = optimal_plane(samples, focus=focus)
            f_h = flatten_parallel(samples, focus, normal=heur)
            f_m = flatten_parallel(samples, focus, normal=meas)
        else:
            f_h = flatten_roi(samples, roi, **_HEURISTIC)
            f_m = flatten_roi(samples, roi)
            focus, meas = f_m.focus, f_m.info["plane"]
        ben = flatten_bennis(samples, focus)
        verts, uv, faces = _grid_mesh(samples, roi)
        total = FlatMesh(xy=uv, xyz=verts, uv=uv, faces=faces).areas_3d().sum()

        def mean_cover(flat, roi=roi, total=total):
            d = distortion(flat)
            if roi is None:
                return d.mean, d.area_3d.sum() / total
            mask = roi_face_mask(flat, roi)
            return d.region(mask), d.area_3d[mask & np.isfinite(d.per_face)].sum() / total

        (dh, ch), (dm, cm), (db, cb) = (mean_cover(f) for f in (f_h, f_m, ben))
        find = lambda s=samples, f=focus, r=roi: optimal_plane(s, focus=f, roi=r)  # noqa: E731
        lay = lambda s=samples, f=focus, n=meas: flatten_parallel(s, f, normal=n)  # noqa: E731
        search, one = median_time(find, repeat=3), median_time(lay, repeat=3)
        cpu = _least_cpu(find, 5) / _least_cpu(lay, 15)
        rows.append(
            Row(
                f"D table: {name}",
                search,
                "one flattening, given plane",
                one,
                f"D heuristic {dh:.4f} (cover {ch:.2f}) | measured {dm:.4f} ({cm:.2f}, "
                f"phi {meas.info['phi']:.1f} psi {meas.info['psi']:.1f}) | Bennis {db:.4f} "
                f"({cb:.2f}) | LSCM {_lscm_d(samples, roi):.4f}; search/one CPU {cpu:.1f}x",
            )
        )
    return rows


def _radial_reference_row(ts) -> Row:
    """Does the radial reference direction V_a change D? Sweep it on the chest wall."""
    chest = chest_wall()
    focus = ts.centre(chest)
    refs = np.arange(0.0, 360.0, 15.0)
    spread = []
    for dtheta in (FULL_DTHETA, MAX_COARSE_DTHETA):
        d = [
            distortion(flatten_radial(chest, focus, dtheta=dtheta, reference=r)).mean for r in refs
        ]
        spread.append(f"dθ={dtheta:g}°: D {min(d):.6f}..{max(d):.6f}")
    one = median_time(lambda: flatten_radial(chest, focus), repeat=3)
    return Row(
        "radial: reference V_a swept (chest wall)",
        one,
        "-",
        None,
        f"{len(refs)} directions, {'; '.join(spread)}",
    )
