"""A session's recorded volume is opened unasked only inside the session's own folder."""

import os

import pytest

from napari_curved_sections.io.document import VolumeSpec
from napari_curved_sections.io.provenance import outside_document


def _spec(source):
    eye = [[float(i == j) for j in range(4)] for i in range(4)]
    return VolumeSpec(source=source, affine=eye, shape=[4, 4, 4], dtype="uint8")


@pytest.mark.parametrize("source", ["../x.nii.gz", "scans/../../x.nii.gz", "/usr", "/etc/passwd"])
def test_paths_outside_the_folder_need_the_users_word(source, tmp_path):
    (tmp_path / "s").mkdir()
    why = outside_document(_spec(source), tmp_path / "s" / "a.curved.json")
    assert why is not None and "outside the session's folder" in why and source in why
    assert "\n" not in why


@pytest.mark.parametrize("source", ["sample:phantom_small", "vol.nii.gz", "scans/deep/v.zarr"])
def test_samples_and_paths_inside_are_opened(source, tmp_path):
    assert outside_document(_spec(source), tmp_path / "a.curved.json") is None
    inside = str(tmp_path / "scans" / "v.nii.gz")
    assert outside_document(_spec(inside), tmp_path / "a.curved.json") is None


def test_a_symlink_out_of_the_folder_is_outside(tmp_path):
    (tmp_path / "s").mkdir()
    os.symlink("/usr", tmp_path / "s" / "link")
    assert outside_document(_spec("link"), tmp_path / "s" / "a.curved.json") is not None
    assert outside_document(_spec("/usr"), None) is not None  # no folder to confine to
