import copy

import numpy as np
import pytest

from napari_curved_sections.io import Document, save_document

DOC = {
    "format": "napari-curved-sections",
    "version": 1,
    "units": "mm",
    "curves": [
        {"name": "a", "points": [[10.0, 10.0, 5.0], [20.0, 22.0, 12.0], [30, 15, 20.0]]},
        {"name": "b", "points": [[10.0, 5.0, 5.0], [12.0, 20.0, 8.0], [10.0, 33.0, 10.0]]},
        {"name": "c", "points": [[30.0, 5.0, 18.0], [32.0, 20.0, 20.0], [30, 33, 22.0]]},
    ],
    "surfaces": [
        {"name": "cpr", "type": "ruled", "curves": ["a"], "width": 8.0, "theta": 20.0,
         "flatten": {"method": "ruled", "pixel_size": 0.5}},
        {"name": "sheet", "type": "coons", "curves": ["b", "c"],
         "flatten": {"method": "parallel", "pixel_size": 0.5, "focus": [0.5, 0.5]}},
    ],
}  # fmt: skip


@pytest.fixture
def doc_data():
    return copy.deepcopy(DOC)


@pytest.fixture
def doc_path(tmp_path):
    path = tmp_path / "small.curved.json"
    save_document(Document.from_data(DOC), path)
    return path


@pytest.fixture
def npy_volume(tmp_path):
    path = tmp_path / "vol.npy"
    z, y, x = np.meshgrid(*(np.arange(40.0),) * 3, indexing="ij")
    np.save(path, z + 2 * y + 3 * x)
    return path
