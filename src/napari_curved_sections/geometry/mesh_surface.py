"""A triangle mesh with disk topology, flattened like the parametric surfaces (methods §10.2).

A napari Surface layer, a PLY/OBJ/GIfTI file or ``skimage.measure.marching_cubes`` of a label
cut by a plane gives ``(vertices (V, 3), faces (F, 3))`` in world ``(z, y, x)``.
:class:`MeshSurface` validates it once — one connected, edge-manifold, orientable patch
with a single boundary loop and Euler characteristic 1 (a topological disk) — and keeps
what the flattenings need: unit face and vertex normals, face areas, the edge adjacency, a
curvedness per face for the optimal plane, and surface parameters ``uv`` per vertex.

``uv`` is the Tutte embedding (boundary on the unit circle by arc length, every interior
vertex the mean of its neighbours), which is one-to-one on a disk: it plays the role of
``(u, v)`` on parametric surfaces (flat meshes carry it, texture atlases and ROIs live in
it), with ``u_range = v_range = (-1, 1)``. Distances are never measured in ``uv``.

Exact duplicate vertices (as in STL or per-face exports) are welded and unused ones
dropped before the checks; faces repeating a vertex are dropped. Faces are re-oriented
consistently with the first face (so normals agree across the mesh).
"""

from __future__ import annotations

import numpy as np

from .._validation import as_points

#: Most vertices the Tutte parameterization is solved for directly.
MAX_VERTICES = 4_000_000


class MeshSurface:
    """A disk-topology triangle mesh in world ``(z, y, x)`` (methods §10.2).

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
        World positions ``(z, y, x)``.
    faces : array_like of int, shape (F, 3)
        Triangles, indices into ``vertices``.

    Attributes
    ----------
    vertices : ndarray (V', 3)
        After welding duplicates and dropping unused vertices (read-only).
    faces : ndarray (F', 3)
        Consistently oriented (read-only).
    vertex_map : ndarray (V,)
        Index in ``vertices`` of each input vertex (``-1`` for an unused one).
    face_normals, vertex_normals : ndarray
        Unit normals (vertex: area-weighted mean of its faces).
    face_areas : ndarray (F',)
    uv : ndarray (V', 2)
        Tutte parameters in the unit disk.
    nbr, nbr_edge : ndarray (F', 3)
        Neighbouring face across each local edge (``-1`` on the boundary) and the edge's
        local index there.
    boundary : ndarray of int
        The boundary loop, vertex indices (not repeating the first).
    u_range, v_range : (float, float)
        ``(-1, 1)``: the range of ``uv``.

    Raises
    ------
    ValueError
        Malformed arrays, or a mesh that is not a disk: an edge shared by more than two
        faces, a vertex where two sheets touch, several pieces, a Möbius-like
        (non-orientable) patch, no boundary (a closed surface: cut it), several boundary
        loops (holes or a tube: cut it open), or handles.

    Examples
    --------
    >>> v = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 0], [0, 1, 1]], float)
    >>> m = MeshSurface(v, [[0, 1, 3], [0, 3, 2]])
    >>> float(m.area), len(m.boundary)
    (1.0, 4)
    """

    masked = False
    u_range = (-1.0, 1.0)
    v_range = (-1.0, 1.0)

    def __init__(self, vertices, faces):
        verts = as_points(vertices, "vertices", min_count=3)
        f = _as_faces(faces, len(verts))
        verts, f, self.vertex_map = _weld(verts, f)
        _check_topology(f, len(verts))  # raises on what is not a disk
        f = _orient(f, len(verts))
        self.vertices, self.faces = verts, f
        a, b, c = (verts[f[:, i]] for i in range(3))
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        self.face_areas = 0.5 * area2
        if not (self.face_areas > 0).any():
            raise ValueError("the mesh has no face of non-zero area; check the vertices")
        with np.errstate(invalid="ignore", divide="ignore"):
            fn = cross / area2[:, None]
        fn[area2 == 0] = 0.0
        self.face_normals = fn
        vn = np.zeros_like(verts)
        for i in range(3):
            np.add.at(vn, f[:, i], cross)
        norm = np.linalg.norm(vn, axis=1)
        bad = norm == 0
        vn[~bad] /= norm[~bad, None]
        if bad.any():  # a vertex only on zero-area faces: the mean normal of the mesh
            mean = cross.sum(axis=0)
            vn[bad] = mean / max(np.linalg.norm(mean), 1e-300)
        self.vertex_normals = vn
        from ..flatten._radial_kernels import edge_neighbours

        self.nbr, self.nbr_edge = edge_neighbours(f, len(verts))
        self.boundary = _boundary_loop(f)
        self.uv = _tutte(verts, f, self.boundary)
        for arr in (
            self.vertices,
            self.faces,
            self.face_normals,
            self.vertex_normals,
            self.uv,
            self.face_areas,
            self.nbr,
            self.nbr_edge,
        ):
            arr.setflags(write=False)
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        self.edge_length = float(np.linalg.norm(verts[e[:, 0]] - verts[e[:, 1]], axis=1).mean())
        self._index = None
        self._curvedness = None

    # ---- geometry ----------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def area(self) -> float:
        return float(self.face_areas.sum())

    def area_centroid(self) -> np.ndarray:
        """Area-weighted mean of the face centroids ``(3,)`` (generally off the mesh)."""
        cent = self.vertices[self.faces].mean(axis=1)
        w = self.face_areas
        return (cent * w[:, None]).sum(axis=0) / w.sum()

    def data_centre(self) -> tuple[float, float]:
        """``(u, v)`` of the mesh point nearest its area centroid: the default focus of
        every flattening (:func:`~napari_curved_sections.flatten.focus.default_focus`)."""
        face, bary, _ = self.closest_point(self.area_centroid())
        u, v = self.uv_of(face, bary)
        return float(u), float(v)

    def closest_point(self, point) -> tuple[int, np.ndarray, np.ndarray]:
        """The point of the mesh nearest ``point`` (3,).

        Returns
        -------
        face : int
        bary : ndarray (3,)
            Barycentric coordinates in that face.
        position : ndarray (3,)
        """
        p = as_points(np.reshape(np.asarray(point, dtype=np.float64), (1, 3)), "focus")[0]
        tri = self.vertices[self.faces]
        q, bary = _closest_on_triangles(p, tri)
        d = np.einsum("ij,ij->i", q - p, q - p)
        f = int(np.argmin(d))
        return f, bary[f], q[f]

    def normal_at(self, face: int, bary) -> np.ndarray:
        """Unit normal at a point of a face: barycentric mean of its vertex normals."""
        n = np.asarray(bary, float) @ self.vertex_normals[self.faces[face]]
        size = np.linalg.norm(n)
        return n / size if size > 0 else self.face_normals[face].copy()

    def uv_of(self, face: int, bary) -> np.ndarray:
        return np.asarray(bary, float) @ self.uv[self.faces[face]]

    def point_at_uv(self, uv) -> np.ndarray:
        """World point ``(3,)`` of Tutte parameters ``(u, v)`` (inside the unit disk)."""
        from ..flatten._locate import FaceIndex

        if self._index is None:
            self._index = FaceIndex(self.uv, self.faces)
        q = np.asarray(uv, dtype=np.float64).reshape(1, 2)
        if q.shape != (1, 2) or not np.isfinite(q).all():
            raise ValueError(f"focus must be (u, v) mesh parameters, got {uv!r}")
        face, bary = self._index.query(q)
        if face[0] < 0:
            raise ValueError(
                f"(u, v) = {tuple(q[0])} lies outside the mesh's parameter disk |uv| <= 1"
            )
        return bary[0] @ self.vertices[self.faces[face[0]]]

    def mask(self, u, v) -> np.ndarray:
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        return np.ones(u.shape, dtype=bool)

    @property
    def curvedness(self) -> np.ndarray:
        """Curvedness ``sqrt(k1² + k2²)`` per face ``(F,)`` from the vertex normals.

        Per face, the shape operator ``S`` (2 × 2 in the face's tangent frame) fitting
        ``ΔN = S ΔX`` on its three edges (least squares, symmetrized), Rusinkiewicz (2004);
        the curvedness is its Frobenius norm.
        """
        if self._curvedness is None:
            self._curvedness = _face_curvedness(
                self.vertices, self.faces, self.vertex_normals, self.face_normals
            )
        return self._curvedness


# ---- validation ---------------------------------------------------------------------------
def _as_faces(faces, n_vertices: int) -> np.ndarray:
    try:
        f = np.asarray(faces)
    except (TypeError, ValueError):
        raise ValueError("faces must be an (F, 3) integer array") from None
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"faces must be a non-empty (F, 3) integer array, got shape {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        if not np.issubdtype(f.dtype, np.floating) or not np.all(np.mod(f, 1) == 0):
            raise ValueError(f"faces must hold integer vertex indices, got dtype {f.dtype}")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= n_vertices:
        raise ValueError(
            f"faces index vertices 0..{n_vertices - 1}; got indices {int(f.min())}..{int(f.max())}"
        )
    return f


def _weld(verts: np.ndarray, f: np.ndarray):
    """Weld exactly coincident vertices, drop faces repeating a vertex and unused vertices."""
    uniq, inverse = np.unique(verts, axis=0, return_inverse=True)
    f = inverse.reshape(-1)[f]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    f = f[ok]
    if len(f) == 0:
        raise ValueError("every face repeats a vertex (zero-area faces only); check the faces")
    used = np.zeros(len(uniq), dtype=bool)
    used[f.ravel()] = True
    new = np.full(len(uniq), -1, dtype=np.int64)
    new[used] = np.arange(int(used.sum()))
    vmap = new[inverse.reshape(-1)]
    return np.ascontiguousarray(uniq[used]), new[f], vmap


def _edges(f: np.ndarray):
    """Undirected edges: ``(unique (E, 2), per face-edge id (3F,), counts (E,))``."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = np.sort(e, axis=1)
    uniq, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return uniq, inv.reshape(-1), counts


def _check_topology(f: np.ndarray, n_vertices: int) -> None:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    uniq, inv, counts = _edges(f)
    if (counts > 2).any():
        raise ValueError(
            f"the mesh is not manifold: {int((counts > 2).sum())} edge(s) are shared by more "
            "than two faces; remove the extra faces (e.g. keep one sheet of the surface)"
        )
    boundary = uniq[counts == 1]
    if len(boundary) == 0:
        raise ValueError(
            "the mesh is closed (it has no boundary): it is not a disk; cut it open, e.g. "
            "keep the faces on one side of a plane"
        )
    deg = np.bincount(boundary.ravel(), minlength=n_vertices)
    if (deg > 2).any():
        raise ValueError(
            f"the mesh is not manifold: {int((deg > 2).sum())} vertex/vertices join several "
            "pieces of the boundary (two sheets touching at a point); separate them"
        )
    nf = len(f)
    # faces adjacent across interior edges
    fe = np.tile(np.arange(nf), 3)
    order = np.argsort(inv, kind="stable")
    s_inv, s_face = inv[order], fe[order]
    pair = np.flatnonzero(s_inv[1:] == s_inv[:-1])
    adj = coo_matrix((np.ones(len(pair)), (s_face[pair], s_face[pair + 1])), shape=(nf, nf))
    n_comp, _ = connected_components(adj, directed=False)
    if n_comp > 1:
        raise ValueError(
            f"the mesh has {n_comp} separate pieces; pass one connected patch (e.g. the "
            "largest connected component)"
        )
    # non-manifold vertices inside: the faces around a vertex must form one fan
    loops = _boundary_count(boundary)
    euler = n_vertices - len(uniq) + nf
    if loops != 1:
        raise ValueError(
            f"the mesh has {loops} boundary loops: it is not a disk (a tube or a patch with "
            "holes); cut it so that one boundary remains, or fill the holes"
        )
    if euler != 1:
        raise ValueError(
            f"the mesh is not a disk (Euler characteristic {euler}, a disk has 1: it has "
            "handles or vertices where sheets touch); cut it into a disk-like patch"
        )


def _boundary_count(boundary: np.ndarray) -> int:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    verts, local = np.unique(boundary.ravel(), return_inverse=True)
    local = local.reshape(-1, 2)
    n = len(verts)
    g = coo_matrix((np.ones(len(local)), (local[:, 0], local[:, 1])), shape=(n, n))
    return int(connected_components(g, directed=False)[0])


def _orient(f: np.ndarray, n_vertices: int) -> np.ndarray:
    """Faces flipped to agree with face 0 across every interior edge (BFS)."""
    from collections import deque

    nf = len(f)
    _, inv, _ = _edges(f)
    e_dir = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    fe = np.tile(np.arange(nf), 3)
    order = np.argsort(inv, kind="stable")
    s_inv = inv[order]
    pair = np.flatnonzero(s_inv[1:] == s_inv[:-1])
    a, b = order[pair], order[pair + 1]  # face-edge slots sharing an edge
    same = e_dir[a, 0] == e_dir[b, 0]  # same direction: inconsistent orientation
    fa, fb = fe[a], fe[b]
    if not same.any():
        return np.ascontiguousarray(f)
    nbrs = [[] for _ in range(nf)]
    for x, y, s in zip(fa.tolist(), fb.tolist(), same.tolist(), strict=True):
        nbrs[x].append((y, s))
        nbrs[y].append((x, s))
    flip = np.full(nf, -1, dtype=np.int64)
    flip[0] = 0
    queue = deque([0])
    while queue:
        x = queue.popleft()
        for y, s in nbrs[x]:
            want = flip[x] ^ int(s)
            if flip[y] < 0:
                flip[y] = want
                queue.append(y)
            elif flip[y] != want:
                raise ValueError(
                    "the mesh is not orientable (a Möbius-like strip): it is not a disk"
                )
    out = f.copy()
    out[flip == 1] = out[flip == 1][:, ::-1]
    return np.ascontiguousarray(out)


def _boundary_loop(f: np.ndarray) -> np.ndarray:
    """The one boundary loop, ordered along its (oriented) edges."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    _, inv, counts = _edges(f)
    b = e[counts[inv] == 1]
    nxt = dict(zip(b[:, 0].tolist(), b[:, 1].tolist(), strict=True))
    start = int(b[0, 0])
    loop, cur = [start], nxt[start]
    while cur != start:
        loop.append(cur)
        cur = nxt[cur]
    return np.asarray(loop, dtype=np.int64)


def _tutte(verts, f, boundary) -> np.ndarray:
    """Tutte embedding: boundary on the unit circle by arc length, interior harmonic."""
    from scipy.sparse import coo_matrix, csr_matrix
    from scipy.sparse.linalg import spsolve

    n = len(verts)
    if n > MAX_VERTICES:
        raise ValueError(f"the mesh has {n} vertices, more than {MAX_VERTICES}; decimate it first")
    seg = np.linalg.norm(np.diff(verts[np.r_[boundary, boundary[:1]]], axis=0), axis=1)
    t = np.concatenate([[0.0], np.cumsum(seg)[:-1]]) / max(seg.sum(), 1e-300)
    uv = np.zeros((n, 2))
    uv[boundary, 0] = np.cos(2 * np.pi * t)
    uv[boundary, 1] = np.sin(2 * np.pi * t)
    is_b = np.zeros(n, dtype=bool)
    is_b[boundary] = True
    interior = np.flatnonzero(~is_b)
    if len(interior) == 0:
        return uv
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    i, j = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
    adj = csr_matrix(coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)))
    deg = np.asarray(adj.sum(axis=1)).ravel()
    lap = (csr_matrix(coo_matrix((deg, (np.arange(n), np.arange(n))), shape=(n, n))) - adj).tocsr()
    a = lap[interior][:, interior].tocsc()
    rhs = -(lap[interior][:, np.flatnonzero(is_b)] @ uv[is_b])
    sol = spsolve(a, rhs)
    uv[interior] = np.asarray(sol).reshape(-1, 2)
    return uv


def _closest_on_triangles(p: np.ndarray, tri: np.ndarray):
    """Closest point to ``p`` on every triangle ``tri`` (F, 3, 3) and its barycentrics.

    Ericson, *Real-Time Collision Detection* §5.1.5, vectorized over the triangles.
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    n = len(tri)
    bary = np.zeros((n, 3))
    done = np.zeros(n, dtype=bool)

    def put(mask, w):
        m = mask & ~done
        bary[m] = w[m] if np.ndim(w) == 2 else w
        done[m] = True

    with np.errstate(invalid="ignore", divide="ignore"):
        put((d1 <= 0) & (d2 <= 0), np.array([1.0, 0, 0]))
        put((d3 >= 0) & (d4 <= d3), np.array([0, 1.0, 0]))
        put((d6 >= 0) & (d5 <= d6), np.array([0, 0, 1.0]))
        v = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), np.stack([1 - v, v, 0 * v], 1))
        w = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), np.stack([1 - w, 0 * w, w], 1))
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), np.stack([0 * w, 1 - w, w], 1))
        den = 1.0 / (va + vb + vc)
        v, w = vb * den, vc * den
        put(np.ones(n, dtype=bool), np.stack([1 - v - w, v, w], 1))
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    q = np.einsum("fk,fki->fi", bary, tri)
    return q, bary


def _face_curvedness(verts, f, vn, fn) -> np.ndarray:
    p = verts[f]  # (F, 3, 3)
    nrm = vn[f]
    t1 = p[:, 1] - p[:, 0]
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
    t2 = np.cross(fn, t1)
    out = np.zeros(len(f))
    # edges and normal differences in the (t1, t2) frame: (F, 3 edges, 2)
    de = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]], 1)
    dn = np.stack([nrm[:, 1] - nrm[:, 0], nrm[:, 2] - nrm[:, 1], nrm[:, 0] - nrm[:, 2]], 1)
    e2 = np.stack([np.einsum("fki,fi->fk", de, t1), np.einsum("fki,fi->fk", de, t2)], -1)
    n2 = np.stack([np.einsum("fki,fi->fk", dn, t1), np.einsum("fki,fi->fk", dn, t2)], -1)
    # least squares S (2 × 2) with e2 @ S.T ≈ n2, per face
    ete = np.einsum("fki,fkj->fij", e2, e2)
    etn = np.einsum("fki,fkj->fij", e2, n2)
    ok = np.abs(np.linalg.det(ete)) > 1e-300
    s = np.zeros((len(f), 2, 2))
    s[ok] = np.linalg.solve(ete[ok], etn[ok])
    s = 0.5 * (s + np.swapaxes(s, 1, 2))
    out = np.sqrt((s**2).sum(axis=(1, 2)))
    return np.where(np.isfinite(out), out, 0.0)
