"""The measured plane search of ``optimal_plane(objective="distortion")`` (issue 14).

The objective is the area-weighted mean distortion ``D`` (``distortion(flat).mean``, or
``.region(roi_face_mask(flat, roi))`` with a ROI) of the parallel-planes flattening at a
fixed focus, as a function of the plane normal ``N_p``. It is measured, not modelled: each
evaluation lays out the sections (:func:`parallel_sections`) and sums ``D`` over the faces
in one kernel, without assembling a :class:`FlatMesh`.

``N_p(φ, ψ) = cos ψ (cos φ u_1 + sin φ u_2) + sin ψ u_3`` in the heuristic's eigenvectors.
On a coarse grid (about ``_LEVEL_FACES[0]`` triangles, a strided subset of the samples
that keeps the focus lines) φ is swept over half a turn, the best local minima are refined
in ``(φ, ψ)`` by a compass search (``N_p`` may leave the ``(u_1, u_2)`` plane), the best
candidates move to a finer grid and finally to the full samples, where the heuristic's
plane (``φ = ψ = 0``) is always measured too — so the result is never worse than it.

Coverage: a plane whose sections stop early (oblique planes miss the corners of the
domain) would "win" by flattening less. So a candidate must cover as much of the surface
(of the ROI) as the heuristic's plane does and fold no more of it (flat faces against the
dominant orientation); the search charges a shortfall as a penalty, the result is the
admissible candidate of least mean ``D`` measured on the full grid.
"""

from __future__ import annotations

import math

import numpy as np

from . import _kernels
from ._sections import FocusGrid, parallel_sections

# Triangles of the coarse and the middle search grids (the last level is the full grid).
_LEVEL_FACES = (1_000, 4_000)
# φ sweep step on the coarse grid (degrees, over [0°, 180°): N_p and -N_p give one plane).
_SWEEP = 15.0
# Compass steps (degrees) per level (the full grid only picks among the carried
# candidates), and the local minima of the sweep refined.
_STEPS = ((6.0, 3.0, 1.5), (0.75, 0.25), ())
_N_MINIMA = 2
# Candidates carried from one level to the next.
_CARRY = 2
# Moves per compass step before it is halved anyway.
_MAX_MOVES = 6
# |ψ| limit (degrees): near u_3 (the mean normal) the planes turn tangent to the surface.
_PSI_MAX = 80.0
# Admissible: covered area >= (1 - tolerance) × the heuristic's and folded area <= the
# heuristic's + _FOLD_TOL × its covered area; the search adds _PENALTY × the shortfall (as
# a fraction of the heuristic's covered area) to the mean D of a plane that is not.
_PENALTY = 2.0
# A plane replaces the heuristic's only if it lowers the mean D by more than this fraction
# (rounding does not move an already isometric flattening).
_GAIN = 1e-9
_COVER_TOL = 2e-3
# With a ROI the faces counted are those whose (u, v) centroid lies inside, so how faces
# straddle its boundary moves the covered area by about a percent from plane to plane.
_COVER_TOL_ROI = 2e-2
_FOLD_TOL = 1e-3


def _strided(n: int, keep: int, stride: int) -> np.ndarray:
    """Indices ``keep ± k·stride`` in ``[0, n)`` plus both ends."""
    idx = np.concatenate([np.arange(keep, -1, -stride), np.arange(keep, n, stride), [0, n - 1]])
    return np.unique(idx)


class Objective:
    """Mean ``D`` of the parallel-planes flattening at one focus, per grid level."""

    def __init__(self, samples, focus, polygon=None):
        full = FocusGrid.of(samples, focus)
        nu, nv = full.points.shape[:2]
        faces = 2 * (nu - 1) * (nv - 1)
        self.levels = []
        for target in _LEVEL_FACES:
            stride = round(math.sqrt(faces / target))
            if stride >= 2 and (not self.levels or stride < self.levels[-1][0]):
                iu = _strided(nu, full.iu, stride)
                iv = _strided(nv, full.iv, stride)
                sub = FocusGrid(
                    full.u[iu],
                    full.v[iv],
                    full.points[np.ix_(iu, iv)],
                    full.normals[np.ix_(iu, iv)],
                    int(np.searchsorted(iu, full.iu)),
                    int(np.searchsorted(iv, full.iv)),
                )
                self.levels.append((stride, sub))
        self.levels = [g for _, g in self.levels] + [full]
        if polygon is None:
            self.polygon = np.empty((0, 2))
            self.slabs = (0.0, 1.0, np.zeros(2, dtype=np.int64), np.empty(0, dtype=np.int64))
        else:
            self.polygon = np.ascontiguousarray(polygon, np.float64)
            self.slabs = _kernels.polygon_slabs(self.polygon, max(len(self.polygon) // 2, 1))
        self.cover_tol = _COVER_TOL if polygon is None else _COVER_TOL_ROI
        self.evaluations = 0
        self._out = np.empty(4)

    def measure(self, level: int, n_p: np.ndarray) -> tuple[float, float, float]:
        """``(mean D, covered 3D area, folded 3D area)``; mean ``inf`` where no flattening."""
        self.evaluations += 1
        try:
            sec = parallel_sections(self.levels[level], n_p)
        except ValueError:  # tangent at the focus, or containing the reference there
            return math.inf, 0.0, 0.0
        out = self._out
        _kernels.grid_distortion(
            sec.pts,
            sec.xy,
            sec.valid,
            sec.agrid,
            sec.bout,
            sec.flip,
            self.polygon,
            self.slabs,
            out,
        )
        mean = out[0] / out[1] if out[1] > 0 else math.inf
        return float(mean), float(out[2]), float(out[3])


class _Search:
    def __init__(self, objective: Objective, basis: np.ndarray):
        self.obj = objective
        self.basis = basis  # rows u_1, u_2, u_3
        self._rows = basis.tolist()
        self.memo: dict = {}

    def normal(self, x) -> np.ndarray:
        phi, psi = math.radians(x[0]), math.radians(x[1])
        a = math.cos(psi) * math.cos(phi)
        b = math.cos(psi) * math.sin(phi)
        c = math.sin(psi)
        (u1, u2, u3) = self._rows
        n = [a * u1[k] + b * u2[k] + c * u3[k] for k in range(3)]
        size = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        return np.array([n[0] / size, n[1] / size, n[2] / size])

    def measured(self, level: int, x) -> tuple[float, float, float]:
        """``Objective.measure`` at ``N_p(φ, ψ)``, remembered."""
        p, q = _canonical(x)
        key = (level, round(p, 9), round(q, 9))
        if key not in self.memo:
            self.memo[key] = self.obj.measure(level, self.normal(x))
        return self.memo[key]

    def deficit(self, level: int, x) -> float:
        """Area covered less or folded more than by the heuristic, as a fraction of its area."""
        _, rc, rf = self.measured(level, (0.0, 0.0))
        _, cover, fold = self.measured(level, x)
        tol = self.obj.cover_tol
        short = max((1 - tol) * rc - cover, 0.0) + max(fold - rf - _FOLD_TOL * rc, 0.0)
        return short / max(rc, 1e-300)

    def score(self, level: int, x) -> float:
        """Mean D, plus ``_PENALTY`` per unit deficit (0 for an admissible plane)."""
        mean = self.measured(level, x)[0]
        if not math.isfinite(mean):
            return math.inf
        return mean + _PENALTY * self.deficit(level, x)

    def refine(self, level: int, x, steps) -> tuple[tuple[float, float], float]:
        fx = self.score(level, x)
        for d in steps:
            for _ in range(_MAX_MOVES):
                best = None
                for dp, ds in ((d, 0.0), (-d, 0.0), (0.0, d), (0.0, -d)):
                    y = (x[0] + dp, min(max(x[1] + ds, -_PSI_MAX), _PSI_MAX))
                    fy = self.score(level, y)
                    if fy < fx:
                        best, fx = y, fy
                        break
                if best is None:
                    break
                x = best
        return x, fx


def _canonical(x) -> tuple[float, float]:
    """``(φ, ψ)`` with ``φ`` in ``[0°, 180°)``: ``N_p(φ + 180°, ψ) = -N_p(φ, -ψ)``."""
    p, q = float(x[0]) % 360.0, float(x[1])
    return (p - 180.0, -q) if p >= 180.0 else (p, q)


def measured_normal(objective: Objective, basis: np.ndarray, seeds=()):
    """Search ``N_p`` minimizing the objective; returns ``(normal, mean D, info)``.

    ``basis`` rows are the heuristic's ``u_1, u_2, u_3``; ``seeds`` further unit normals
    that are candidates on every level, the full grid included (e.g. the whole surface's
    planes for a ROI: the result is then never worse than those either).
    """
    s = _Search(objective, basis)
    n_levels = len(objective.levels)
    sweep = np.arange(0.0, 180.0, _SWEEP)
    values = np.array([s.score(0, (p, 0.0)) for p in sweep])
    # local minima of the circular sweep, best first
    minima = [
        k
        for k in range(len(sweep))
        if values[k] <= values[k - 1] and values[k] <= values[(k + 1) % len(sweep)]
    ]
    minima = sorted(minima, key=lambda k: values[k])[:_N_MINIMA]
    starts = [(float(sweep[k]), 0.0) for k in minima]
    fixed = []
    for n in seeds:
        c = basis @ np.asarray(n, float)
        fixed.append(
            (
                float(np.degrees(np.arctan2(c[1], c[0]))),
                float(np.degrees(np.arcsin(np.clip(c[2], -1, 1)))),
            )
        )
    if n_levels == 1:
        plan = [_STEPS[0] + _STEPS[1] + _STEPS[2]]
    elif n_levels == 2:
        plan = [_STEPS[0], _STEPS[1] + _STEPS[2]]
    else:
        plan = list(_STEPS)
    pool = starts
    for level, steps in enumerate(plan):
        ranked = sorted(
            {_canonical(x) for x in [*pool, *fixed, (0.0, 0.0)]},
            key=lambda x: s.score(level, x),
        )
        best, fbest = s.refine(level, ranked[0], steps)
        cands = sorted(
            [(best, fbest)] + [(x, s.score(level, x)) for x in ranked[1:]], key=lambda t: t[1]
        )
        pool = [x for x, _ in cands[:_CARRY]]
    last = n_levels - 1
    heuristic = s.measured(last, (0.0, 0.0))[0]
    (phi, psi), mean = (0.0, 0.0), heuristic
    for x, _ in cands:
        m = s.measured(last, x)[0]
        if m < mean - _GAIN * heuristic and s.deficit(last, x) == 0:
            (phi, psi), mean = x, m
    phi, psi = _canonical((phi, psi))
    info = {
        "evaluations": objective.evaluations,
        "phi": phi,
        "psi": float(psi),
        "heuristic_distortion": float(heuristic),
        "levels": [g.points.shape[:2] for g in objective.levels],
    }
    return s.normal((phi, psi)), float(mean), info
