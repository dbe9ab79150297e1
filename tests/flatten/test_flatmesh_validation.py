"""FlatMesh and its face index validate their arrays (issue 16): read-only, copied,
reassigned faces checked before locate, fuzzed index arrays a ValueError, never a crash."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from napari_curved_sections import FlatMesh
from napari_curved_sections.flatten._locate import FaceIndex

SRC = Path(__file__).resolve().parents[2] / "src"


XY = [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]]


def _tri_mesh():
    xy = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0], [4.0, 4.0]])
    xyz = np.c_[np.full(4, 2.0), xy]
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    return FlatMesh(xy, xyz, xy.copy(), faces)


# ---- FlatMesh / locate --------------------------------------------------------------------
def test_flatmesh_arrays_are_read_only():
    flat = _tri_mesh()
    for name in ("xy", "xyz", "uv", "faces"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(flat, name)[0, 0] = 10_000_000


def test_flatmesh_reassigned_faces_are_validated_before_locate():
    flat = _tri_mesh()
    flat.locate([[1.0, 1.0]])  # builds the index
    with pytest.raises(ValueError, match="index vertex 10000000"):
        flat.faces = np.array([[0, 1, 10_000_000]])
    flat.faces = np.array([[0, 1, 2]])  # a valid replacement is accepted, index rebuilt
    face, _ = flat.locate([[3.0, 3.0]])
    assert face.tolist() == [-1]


def test_flatmesh_copies_its_inputs():
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    flat = FlatMesh(
        np.zeros((4, 2)) + np.arange(4)[:, None], np.zeros((4, 3)), np.zeros((4, 2)), faces
    )
    faces[0, 0] = 10_000_000
    assert flat.faces.max() == 3


def test_face_index_validates_its_arrays():
    with pytest.raises(ValueError, match="index vertex 5"):
        FaceIndex(np.zeros((3, 2)), np.array([[0, 1, 5]]))
    idx = FaceIndex(np.array(XY), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match=r"shape \(P, 2\)"):
        idx.query(np.zeros((4, 3)))


# ---- fuzz: malformed index arrays never crash the process ---------------------------------
_FUZZ = textwrap.dedent(
    """
    import numpy as np
    from types import SimpleNamespace
    from napari_curved_sections import FlatMesh, extract_texture
    from napari_curved_sections.sampling import rasterize
    from napari_curved_sections.flatten._locate import FaceIndex

    rng = np.random.default_rng(SEED)
    vol = rng.random((6, 6, 6))
    bad = 0
    for trial in range(150):
        n = int(rng.integers(1, 6))
        xy = rng.uniform(-1, 5, (n, 2))
        nf = int(rng.integers(0, 4))
        kind = trial % 5
        if kind == 0:
            faces = rng.integers(-3 * n, 3 * n, (nf, 3))
        elif kind == 1:
            faces = rng.integers(0, n, (nf, int(rng.integers(1, 5))))
        elif kind == 2:
            faces = rng.integers(2**40, 2**62, (nf, 3))
        elif kind == 3:
            faces = rng.integers(0, n, (nf, 3)).astype(np.uint64) - np.uint64(1)
        else:
            faces = rng.integers(0, n, (nf, 3))
        xyz = rng.uniform(0, 5, (int(rng.integers(0, n + 2)), 3))
        calls = (
            lambda: rasterize(xy, faces, 0.5, xyz=xyz),
            lambda: FaceIndex(xy, faces).query(rng.uniform(-1, 5, (20, 2))),
            lambda: FlatMesh(xy, xyz, xy, faces).locate(rng.uniform(-1, 5, (20, 2))),
            lambda: extract_texture(
                SimpleNamespace(xy=xy, xyz=xyz, uv=None, faces=faces), vol, pixel_size=0.5
            ),
        )
        for call in calls:
            try:
                call()
            except ValueError:
                bad += 1
    print("refused", bad)
    """
)


@pytest.mark.parametrize("seed", [0, 1])
def test_fuzzed_index_arrays_raise_valueerror_and_never_crash(seed):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.run(
        [sys.executable, "-c", _FUZZ.replace("SEED", str(seed))],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]  # a segfault is returncode -11
    assert int(proc.stdout.split()[-1]) > 0
