"""Point location in a flat triangle mesh: a uniform bucket grid (numba kernels)."""

from __future__ import annotations

import numba as nb
import numpy as np

from .._threads import readonly
from .._validation import as_faces

# barycentric tolerance: points on a shared edge are claimed by one of its faces
_EPS = 1e-12


class FaceIndex:
    """Bucket grid over the flat mesh's bounding box, built once, queried many times."""

    def __init__(self, xy: np.ndarray, faces: np.ndarray):
        xy = np.ascontiguousarray(xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
            raise ValueError(f"xy must have shape (V, 2) with V > 0, got {xy.shape}")
        if not np.isfinite(xy).all():
            raise ValueError("xy contains NaN or inf; fix the flat mesh")
        faces = as_faces(faces, len(xy))
        # private read-only copies: the query kernel indexes xy by these faces
        self.xy, self.faces = _frozen(xy), _frozen(faces)
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        span = np.maximum(hi - lo, 1e-12)
        # about two faces per cell on average
        n_cells = max(int(np.sqrt(max(len(faces), 1) / 2.0)), 1)
        self.cell = float(max(span.max() / n_cells, 1e-12))
        self.lo = lo
        self.shape = np.maximum(np.ceil(span / self.cell).astype(np.int64), 1)
        self.start, self.items = _build(xy, faces, lo, self.cell, self.shape)

    def query(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (P, 2), got {pts.shape}")
        face = np.empty(len(pts), dtype=np.int64)
        bary = np.zeros((len(pts), 3))
        _query(
            readonly(pts)[0],  # one specialization for frozen and writable points
            self.xy,
            self.faces,
            self.lo,
            self.cell,
            self.shape,
            self.start,
            self.items,
            face,
            bary,
        )
        return face, bary


def _frozen(a: np.ndarray) -> np.ndarray:
    a = a.copy()
    a.setflags(write=False)
    return a


@nb.njit(cache=True, nogil=True)
def _build(xy, faces, lo, cell, shape):
    nx, ny = shape[0], shape[1]
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    for pass_ in range(2):
        if pass_ == 1:
            for i in range(nx * ny):
                counts[i + 1] += counts[i]
            start = counts.copy()
            items = np.empty(counts[-1], dtype=np.int64)
            fill = counts[:-1].copy()
        for f in range(faces.shape[0]):
            x0 = min(xy[faces[f, 0], 0], xy[faces[f, 1], 0], xy[faces[f, 2], 0])
            x1 = max(xy[faces[f, 0], 0], xy[faces[f, 1], 0], xy[faces[f, 2], 0])
            y0 = min(xy[faces[f, 0], 1], xy[faces[f, 1], 1], xy[faces[f, 2], 1])
            y1 = max(xy[faces[f, 0], 1], xy[faces[f, 1], 1], xy[faces[f, 2], 1])
            i0 = min(max(int((x0 - lo[0]) / cell), 0), nx - 1)
            i1 = min(max(int((x1 - lo[0]) / cell), 0), nx - 1)
            j0 = min(max(int((y0 - lo[1]) / cell), 0), ny - 1)
            j1 = min(max(int((y1 - lo[1]) / cell), 0), ny - 1)
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    c = i * ny + j
                    if pass_ == 0:
                        counts[c + 1] += 1
                    else:
                        items[fill[c]] = f
                        fill[c] += 1
    return start, items


@nb.njit(cache=True, nogil=True)
def _query(pts, xy, faces, lo, cell, shape, start, items, face_out, bary_out):
    nx, ny = shape[0], shape[1]
    for p in range(pts.shape[0]):
        px, py = pts[p, 0], pts[p, 1]
        face_out[p] = -1
        fi = (px - lo[0]) / cell
        fj = (py - lo[1]) / cell
        if fi < -1e-9 or fj < -1e-9 or fi > nx + 1e-9 or fj > ny + 1e-9:
            continue
        i = min(max(int(fi), 0), nx - 1)
        j = min(max(int(fj), 0), ny - 1)
        c = i * ny + j
        best = -1.0e300
        for k in range(start[c], start[c + 1]):
            f = items[k]
            a, b, cc = faces[f, 0], faces[f, 1], faces[f, 2]
            ax, ay = xy[a, 0], xy[a, 1]
            bx, by = xy[b, 0] - ax, xy[b, 1] - ay
            cx, cy = xy[cc, 0] - ax, xy[cc, 1] - ay
            det = bx * cy - by * cx
            if det == 0.0:
                continue
            qx, qy = px - ax, py - ay
            l1 = (qx * cy - qy * cx) / det
            l2 = (bx * qy - by * qx) / det
            l0 = 1.0 - l1 - l2
            worst = min(l0, min(l1, l2))
            # keep the face the point is deepest inside (robust on shared edges)
            if worst > best:
                best = worst
                if worst >= -_EPS:
                    face_out[p] = f
                    bary_out[p, 0] = l0
                    bary_out[p, 1] = l1
                    bary_out[p, 2] = l2
