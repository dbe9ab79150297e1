"""Parallel planes, optimal plane, Bennis and ruled flattening (SPEC §4.2–4.7, issue 3).

Run: ``python -m benchmarks flatten`` (``--quick``: smaller sizes, fewer repeats).

* A Coons surface through six wavy marker curves at three mesh sizes (about 5k, 20k and
  80k triangles; quick: 2k, 5k, 20k), optimal plane, focus near the centre:
  - ``parallel one-shot``: ``flatten_parallel(surface, focus, normal=plane, steps=...)``,
    sampling the surface included;
  - ``parallel drag``: the interactive case, a :class:`SurfaceSamples` kept by the UI and a
    focus that moves off the grid every call (one sample row and column re-evaluated);
  - peer: the *same* algorithm with every numba kernel replaced by its pure-Python
    ``py_func`` (same code, interpreted), measured in the same run.
* ``optimal plane``: from cached samples (the UI keeps them) vs numpy's SVD of ``A`` built
  from the same cached arrays (the textbook way to get the smallest eigenvector).
* Bennis (numba vs its pure-Python kernels) and the exact ruled unroll (no peer).
* Distortion notes: the unit hemisphere (sinusoidal figure 1.2290), the thesis
  Table 6-1 surfaces (our definitions, see ``tests/flatten/_flatten_surfaces.py``) and an
  ROI on the mix surface (ROI and whole-surface mean D before and after).
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np

from benchmarks._harness import Row, median_time
from benchmarks._surfaces import hemisphere, wavy_coons
from napari_curved_sections import (
    RuledSurface,
    SurfaceSamples,
    distortion,
    flatten_bennis,
    flatten_parallel,
    flatten_roi,
    flatten_ruled,
    optimal_plane,
)
from napari_curved_sections.flatten import _kernels, roi_face_mask
from napari_curved_sections.flatten.samples import default_steps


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
        rows.append(
            Row(
                f"optimal plane, cached ({samples.points.shape[0] * samples.points.shape[1]} pts)",
                median_time(lambda s=samples: optimal_plane(s), repeat=repeat),
                "numpy SVD of A (cached arrays)",
                median_time(lambda s=samples: _svd_plane(s), repeat=repeat),
                "",
            )
        )
        if n_tri == sizes[1]:
            fresh = median_time(
                lambda st=steps: optimal_plane(surface, steps=st), repeat=max(repeat // 2, 3)
            )
            rows.append(
                Row(f"optimal plane, one-shot ({tag})", fresh, "-", None, "samples + curvedness")
            )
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
        weighted = flatten_parallel(samples, focus)
        unit = flatten_parallel(samples, focus, normal=optimal_plane(samples, weighted=False))
        ben = flatten_bennis(samples, focus)
        ours_t = median_time(lambda s=samples, f=focus: flatten_parallel(s, f), repeat=3)
        ben_t = median_time(lambda s=samples, f=focus: flatten_bennis(s, f), repeat=3)
        tb, tp = thesis[name]
        rows.append(
            Row(
                f"Table 6-1 {name} ({weighted.n_faces} tri)",
                ours_t,
                "flatten_bennis",
                ben_t,
                f"D parallel {distortion(weighted).mean:.4f} (unit w. "
                f"{distortion(unit).mean:.4f}) vs Bennis {distortion(ben).mean:.4f} "
                f"[{ben.info['n_flipped']} flipped]; thesis {tp} vs {tb}",
            )
        )
        if name == "mix":
            rows.append(_roi_row(samples, weighted))
    return rows


def _roi_row(samples: SurfaceSamples, whole) -> Row:
    """ROI-optimal plane and focus (SPEC §4.6) on the mix surface: an ellipse off-centre."""
    t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    roi = np.stack([50.0 + 25.0 * np.cos(t), 10.0 + 20.0 * np.sin(t)], 1)  # (u, v)
    flat = flatten_roi(samples, roi)
    before = distortion(whole).region(roi_face_mask(whole, roi))
    after = distortion(flat).region(roi_face_mask(flat, roi))
    return Row(
        "ROI ellipse on the mix",
        median_time(lambda: flatten_roi(samples, roi), repeat=3),
        "whole-surface optimal",
        median_time(lambda: flatten_parallel(samples, whole.focus), repeat=3),
        f"ROI D {before:.4f} -> {after:.4f}; whole D {distortion(whole).mean:.4f} -> "
        f"{distortion(flat).mean:.4f}; focus -> ({flat.focus[0]:.3g}, {flat.focus[1]:.3g})",
    )
