import copy
import os

# napari cannot render with Qt's offscreen platform on these machines (HEADLESS.md): the
# GUI tests always use the X server pytest-xvfb starts, whatever the shell set
os.environ.pop("QT_QPA_PLATFORM", None)

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# numba compiles on first call: no per-example deadline; CI gets a fixed, moderate budget.
settings.register_profile(
    "default", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "ci",
    deadline=None,
    max_examples=60,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("ci" if os.environ.get("CI") else "default")


@pytest.fixture
def cli_error(capsys):
    """``run(argv)``: the CLI's ``main`` on ``argv`` must exit 2 with one ``error: `` line on
    stderr and no traceback; returns that line."""
    from napari_curved_sections.cli import main

    def run(argv):
        rc = main([str(a) for a in argv])
        err = capsys.readouterr().err
        assert rc == 2, err
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), err
        assert "Traceback" not in err
        return lines[0]

    return run


# a small document (a ruled CPR and a Coons sheet, both with a flattening) and a volume
SMALL_DOC = {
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
    return copy.deepcopy(SMALL_DOC)


@pytest.fixture
def doc_path(tmp_path):
    from napari_curved_sections.io import Document, save_document

    path = tmp_path / "small.curved.json"
    save_document(Document.from_data(SMALL_DOC), path)
    return path


@pytest.fixture
def npy_volume(tmp_path):
    path = tmp_path / "vol.npy"
    z, y, x = np.meshgrid(*(np.arange(40.0),) * 3, indexing="ij")
    np.save(path, z + 2 * y + 3 * x)
    return path


# Tests marked ``slow`` (skip them with ``pytest -m "not slow"``, the developer's loop):
# napari windows (every test using make_napari_viewer, below), subprocesses from an empty
# cache, memory-capped probes, clusters, big fuzz/hang bounds.
# The longest by ``--durations`` on a shared 2-core machine (issue 23); a test listed by
# module covers the whole module. Individual tests may also carry ``@pytest.mark.slow``.
SLOW = (
    "cli/test_cli.py::test_distributed_scheduler_gives_identical_output",
    "cli/test_cli_environment.py",
    "flatten/test_flatmesh_validation.py::test_fuzzed_index_arrays_raise_valueerror_and_never_crash",
    "geometry/test_curve_length.py::test_100k_zigzag_control_points_in_bounded_time",
    "io/test_document_hangs.py::test_adversarial_document_of_the_size_limit_is_scanned_linearly",
    "sampling/test_chunk_validation.py::test_honest_map_blocks_still_samples_like_numpy",
    "test_budget.py::test_oversized_requests_are_refused_before_allocating",
    "test_numba_cache_env.py",
    "plugin/test_first_use.py::test_two_processes_run_each_stage_once",
    "plugin/test_first_use.py::test_marker_dir_is_beside_numbas_cache_and_private",
    "plugin/test_menu.py",
    "sampling/test_sampling_distributed.py",
    "sampling/test_sampling_imports.py::test_no_gui_imports",
    "sampling/test_sampling_memory.py",
    "test_package.py::test_core_imports_without_gui",
    "test_package.py::test_napari_viewer_loads_the_manifest",
    "test_package.py::test_npe2_validate_with_imports",
    "vessel/test_frames.py::test_frames_are_orthonormal_and_follow_the_derivative",
    "vessel/test_frames.py::test_frames_match_a_dense_double_reflection_reference",
    "vessel/test_vessel_budget.py::test_oversized_vessel_images_are_refused_before_allocating",
    "test_readme.py::test_console_snippet_runs",
    "test_compile.py",
    "cli/test_cli.py::test_ome_zarr_volume_in_a_subprocess",
    "cli/test_cli.py::test_bad_input_in_a_subprocess_has_no_traceback",
    "cli/test_cli.py::test_console_script_runs_flatten_without_napari",
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        node = item.nodeid.split("[")[0]
        node = node[len("tests/") :] if node.startswith("tests/") else node
        # a napari window costs 3-30 s per test in software OpenGL: the GUI tests are slow
        # too, so the developer's loop (-m "not slow") is the core, readers and CLI
        gui = "make_napari_viewer" in getattr(item, "fixturenames", ())
        if gui or any(node == s or node.startswith(s + "::") for s in SLOW):
            item.add_marker(pytest.mark.slow)
    # the slow tests first (a stable sort: the same order in every xdist worker), so that
    # with ``-n 2`` a minutes-long test never runs alone at the end of the run
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
