"""Surface meshes out of napari: PLY (binary or ASCII) and OBJ writers, a PLY reader.

Vertices are written as ``x, y, z`` = world ``x, y, z`` (napari's ``(z, y, x)`` reversed,
so other tools show the surface in its physical orientation); faces keep the flat mesh's
vertex order. PLY vertices also carry the surface parameters ``u, v`` and the flat
position ``flat_row, flat_col`` (``FlatMesh.xy``, world units); faces may carry their
distortion ``D``. OBJ carries texture coordinates ``vt`` (by default the vertex's
position in the exported flat image, so image + OBJ is a textured surface).
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["flat_image_texcoords", "read_ply", "write_obj", "write_ply"]

_VERTEX_PROPS = ("x", "y", "z", "u", "v", "flat_row", "flat_col")
_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}


def _mesh_arrays(flat):
    xyz = np.asarray(flat.xyz, dtype=np.float64)
    faces = np.asarray(flat.faces, dtype=np.int64)
    n = len(xyz)
    uv = np.asarray(getattr(flat, "uv", np.zeros((n, 2))), dtype=np.float64)
    xy = np.asarray(getattr(flat, "xy", np.zeros((n, 2))), dtype=np.float64)
    if xyz.shape != (n, 3) or uv.shape != (n, 2) or xy.shape != (n, 2):
        raise ValueError("flat must have xyz (V, 3), uv (V, 2) and xy (V, 2)")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"flat.faces must be (F, 3), got {faces.shape}")
    return xyz, uv, xy, faces


def write_ply(path, flat, *, face_distortion=None, binary: bool = True) -> None:
    """Write the 3D surface mesh of a flat mesh as PLY.

    Parameters
    ----------
    path : str or os.PathLike
    flat : FlatMesh
        ``xyz`` (V, 3) world ``(z, y, x)``, ``uv`` (V, 2), ``xy`` (V, 2), ``faces`` (F, 3).
    face_distortion : array_like (F,), optional
        Per-face ``D`` (e.g. ``distortion(flat).per_face``), written as face property ``D``
        (float64; ``inf`` for collapsed faces).
    binary : bool
        ``binary_little_endian`` (default) or ``ascii`` (floats with ``repr``, exact).

    Notes
    -----
    Vertex element: ``double x, y, z`` (world x, y, z), ``double u, v``,
    ``double flat_row, flat_col``. Face element: ``list uchar int vertex_indices`` and
    optionally ``double D``.
    """
    xyz, uv, xy, faces = _mesh_arrays(flat)
    if faces.size and faces.max() >= np.iinfo(np.int32).max:
        raise ValueError("too many vertices for PLY int indices")
    vert = np.empty(len(xyz), dtype=[(p, "<f8") for p in _VERTEX_PROPS])
    vert["x"], vert["y"], vert["z"] = xyz[:, 2], xyz[:, 1], xyz[:, 0]
    vert["u"], vert["v"] = uv[:, 0], uv[:, 1]
    vert["flat_row"], vert["flat_col"] = xy[:, 0], xy[:, 1]
    face_fields = [("n", "u1"), ("i", "<i4", (3,))]
    if face_distortion is not None:
        d = np.asarray(face_distortion, dtype=np.float64)
        if d.shape != (len(faces),):
            raise ValueError(f"face_distortion must have shape ({len(faces)},), got {d.shape}")
        face_fields.append(("D", "<f8"))
    face = np.empty(len(faces), dtype=face_fields)
    face["n"], face["i"] = 3, faces
    if face_distortion is not None:
        face["D"] = d
    header = [
        "ply",
        f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
        "comment napari-curved-sections surface mesh; x y z = world x y z; "
        "u v = surface parameters; flat_row flat_col = flat view position",
        f"element vertex {len(vert)}",
        *(f"property double {p}" for p in _VERTEX_PROPS),
        f"element face {len(face)}",
        "property list uchar int vertex_indices",
        *(["property double D"] if face_distortion is not None else []),
        "end_header",
    ]
    with open(os.fspath(path), "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            fh.write(vert.tobytes())
            fh.write(face.tobytes())
        else:
            for row in vert:
                fh.write((" ".join(repr(float(x)) for x in row) + "\n").encode("ascii"))
            for row in face:
                extra = f" {float(row['D'])!r}" if face_distortion is not None else ""
                i, j, k = (int(x) for x in row["i"])
                fh.write(f"3 {i} {j} {k}{extra}\n".encode("ascii"))


def read_ply(path) -> dict:
    """Read a PLY file written by :func:`write_ply` (or any triangle PLY of that layout).

    Supports ``ascii`` and ``binary_little_endian``, scalar properties and one
    ``list uchar int`` (or ``list uchar uint``) of triangles per face.

    Returns
    -------
    dict
        ``"vertex"``: dict of property name → ndarray (V,); ``"faces"``: (F, 3) int64;
        ``"face"``: dict of other face property name → ndarray (F,).
    """
    with open(os.fspath(path), "rb") as fh:
        if fh.readline().strip() != b"ply":
            raise ValueError(f"{path}: not a PLY file")
        fmt, elements = None, []
        while True:
            line = fh.readline()
            if not line:
                raise ValueError(f"{path}: PLY header has no end_header")
            words = line.decode("ascii").split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                elements.append((words[1], int(words[2]), []))
            elif words[0] == "property":
                elements[-1][2].append(words[1:])
            elif words[0] == "end_header":
                break
        if fmt not in ("ascii", "binary_little_endian"):
            raise ValueError(f"{path}: unsupported PLY format {fmt!r}")
        body = fh.read()
    out = {"vertex": {}, "face": {}, "faces": np.zeros((0, 3), dtype=np.int64)}
    tokens = body.split() if fmt == "ascii" else None
    pos = 0
    for name, count, props in elements:
        fields = []
        for p in props:
            if p[0] == "list":
                if p[1] not in ("uchar", "uint8"):
                    raise ValueError(f"{path}: unsupported list count type {p[1]}")
                fields += [("_n", "u1"), (p[3], "<" + _PLY_TYPES[p[2]], (3,))]
            else:
                fields.append((p[1], "<" + _PLY_TYPES[p[0]]))
        dtype = np.dtype(fields)
        if fmt == "ascii":
            n_cols = sum(int(np.prod(dtype[f].shape or (1,))) for f in dtype.names)
            rows = np.array(tokens[pos : pos + count * n_cols], dtype=object).reshape(
                count, n_cols
            )
            pos += count * n_cols
            arr = np.empty(count, dtype=dtype)
            col = 0
            for f in dtype.names:
                width = int(np.prod(dtype[f].shape or (1,)))
                base = dtype[f].base
                vals = rows[:, col : col + width].astype(
                    np.float64 if base.kind == "f" else np.int64
                )
                arr[f] = vals if width > 1 else vals[:, 0]
                col += width
        else:
            arr = np.frombuffer(body, dtype=dtype, count=count, offset=pos)
            pos += count * dtype.itemsize
        if "_n" in dtype.names and np.any(arr["_n"] != 3):
            raise ValueError(f"{path}: only triangle faces are supported")
        target = out["vertex"] if name == "vertex" else out["face"]
        for f in dtype.names:
            if f == "_n":
                continue
            if dtype[f].shape:
                out["faces"] = np.asarray(arr[f], dtype=np.int64)
            else:
                target[f] = np.array(arr[f])
    return out


def flat_image_texcoords(flat, image) -> np.ndarray:
    """Texture coordinates ``(V, 2)`` of each vertex in an exported flat image.

    ``(s, t)`` in ``[0, 1]`` with ``s`` along columns and ``t`` upwards (OBJ convention:
    ``t = 0`` is the image's last row), from ``image.origin`` and ``image.pixel_size``
    (pixel centres at ``origin + (r, c) * pixel_size``).
    """
    h, w = image.shape
    rc = (np.asarray(flat.xy, dtype=np.float64) - np.asarray(image.origin)) / image.pixel_size
    s = (rc[:, 1] + 0.5) / w
    t = 1.0 - (rc[:, 0] + 0.5) / h
    return np.stack([s, t], axis=-1)


#: OBJ lines formatted at once.
_LINES = 1 << 16


def write_obj(path, flat, *, texcoords=None, mtllib: str | None = None) -> None:
    """Write the 3D surface mesh as Wavefront OBJ with texture coordinates.

    Parameters
    ----------
    path : str or os.PathLike
    flat : FlatMesh
    texcoords : array_like (V, 2), optional
        ``vt`` per vertex; default ``uv`` normalized to ``[0, 1]`` over its range (pass
        :func:`flat_image_texcoords` to texture with the exported flat image).
    mtllib : str, optional
        Name of a material library to reference (``mtllib`` / ``usemtl flat``).

    Notes
    -----
    ``v`` lines are world ``x y z`` (napari order reversed), written with ``repr``.
    """
    xyz, uv, _, faces = _mesh_arrays(flat)
    if texcoords is None:
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        texcoords = (uv - lo) / np.where(hi > lo, hi - lo, 1.0)
    vt = np.asarray(texcoords, dtype=np.float64)
    if vt.shape != (len(xyz), 2):
        raise ValueError(f"texcoords must have shape ({len(xyz)}, 2), got {vt.shape}")
    # written in blocks: the text of a large mesh is never held whole
    with open(os.fspath(path), "w", encoding="ascii") as fh:
        fh.write("# napari-curved-sections surface mesh; v = world x y z\n")
        if mtllib:
            fh.write(f"mtllib {mtllib}\n")
        for lo in range(0, len(xyz), _LINES):
            fh.writelines(
                f"v {p[2]!r} {p[1]!r} {p[0]!r}\n" for p in xyz[lo : lo + _LINES].tolist()
            )
        for lo in range(0, len(vt), _LINES):
            fh.writelines(f"vt {s!r} {t!r}\n" for s, t in vt[lo : lo + _LINES].tolist())
        if mtllib:
            fh.write("usemtl flat\n")
        for lo in range(0, len(faces), _LINES):
            block = (faces[lo : lo + _LINES] + 1).tolist()
            fh.writelines(f"f {a}/{a} {b}/{b} {c}/{c}\n" for a, b, c in block)
