"""Sessions record their volume: VolumeSpec round trip, relative paths, geometry differences."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from napari_curved_sections.io import Document, DocumentError
from napari_curved_sections.io.provenance import (
    geometry_differences,
    resolve_source,
    volume_spec,
    with_document_path,
)

AFFINE = np.array([[2.0, 0, 0, -72], [0, 1.0, 0, -134], [0, 0, 0.5, -98], [0, 0, 0, 1]])


def _doc(spec):
    return Document.from_data(
        {"format": "napari-curved-sections", "version": 1,
         "source_volume": spec.model_dump(exclude_none=True)}
    )  # fmt: skip


def test_round_trip_and_relative_paths(tmp_path):
    (tmp_path / "scans").mkdir()
    scan = tmp_path / "scans" / "t1.nii.gz"
    scan.write_bytes(b"")
    spec = volume_spec(scan, AFFINE, (10, 20, 30), np.uint8, "mm", document=tmp_path / "s.json")
    assert spec.source == "scans/t1.nii.gz"
    doc = _doc(spec)
    again = Document.from_json(doc.to_json())
    assert again == doc and again.source_volume.affine == AFFINE.tolist()
    assert resolve_source(again.source_volume, tmp_path / "s.json") == str(scan.resolve())
    # outside the document's folder: absolute; with_document_path relativises it later
    far = volume_spec(scan, AFFINE, (10, 20, 30), "uint8", document="/elsewhere/s.json")
    assert far.source == scan.resolve().as_posix()
    moved = with_document_path(_doc(far), tmp_path / "s.json")
    assert moved.source_volume.source == "scans/t1.nii.gz"
    assert volume_spec("sample:phantom_small", AFFINE, (3, 4, 5), "int16").source == (
        "sample:phantom_small"
    )


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"affine": [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}, "determinant"),
        ({"affine": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]}, "last row"),
        ({"affine": [[1, 0, 0]]}, "source_volume.affine"),
        ({"shape": [0, 3, 3]}, "source_volume.shape"),
        ({"dtype": "not a dtype!"}, "source_volume.dtype"),
        ({"source": "a\nb"}, "source_volume.source"),
    ],
)
def test_bad_records_are_document_errors(change, field):
    spec = volume_spec("sample:x", np.eye(4), (3, 4, 5), "uint8").model_dump()
    spec.update(change)
    with pytest.raises(DocumentError, match=field):
        Document.from_data({"format": "napari-curved-sections", "version": 1,
                            "source_volume": spec})  # fmt: skip


def test_geometry_differences_name_each_difference():
    spec = volume_spec("sample:x", AFFINE, (10, 20, 30), "uint8", "mm")
    assert geometry_differences(spec, affine=AFFINE, shape=(10, 20, 30), dtype="uint8") == []
    moved = AFFINE.copy()
    moved[:3, 3] += [0, 0, 1.0]
    c, s = np.cos(0.1), np.sin(0.1)
    turned = AFFINE.copy()
    turned[:3, :3] = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ AFFINE[:3, :3]
    bigger = AFFINE.copy()
    bigger[:3, :3] *= 1.5
    got = geometry_differences(spec, affine=moved, shape=(10, 20, 31), dtype="int16", units="um")
    assert [g.split()[0] for g in got] == ["shape", "origin", "dtype", "units"]
    (angle,) = geometry_differences(spec, affine=turned, shape=(10, 20, 30))
    assert f"{np.degrees(0.1):.3g} degrees" in angle
    (size,) = geometry_differences(spec, affine=bigger, shape=(10, 20, 30))
    assert size.startswith("voxel size (3, 1.5, 0.75)")


@settings(max_examples=30, deadline=None)
@given(
    zyx=st.tuples(*[st.integers(5, 300)] * 3),
    frames=st.integers(1, 50),
    channels=st.sampled_from([None, 1, 3, 4]),
)
def test_spatial_shape_of_frames_and_channels(zyx, frames, channels):
    from napari_curved_sections.io.provenance import spatial_shape

    tail = () if channels is None else (channels,)
    assert spatial_shape(zyx) == zyx
    assert spatial_shape((*zyx, *tail)) == zyx
    assert spatial_shape((frames, *zyx, *tail)) == zyx
