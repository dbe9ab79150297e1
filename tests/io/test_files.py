"""Atomic saves: the mode kept, an unpredictable temp name, symlinks followed, the umask."""

import os
import stat

from napari_curved_sections.io import Document, save_document
from napari_curved_sections.io._files import atomic_write_text


# ---- session save -------------------------------------------------------------------------
def test_save_keeps_the_mode_and_uses_an_unpredictable_temp_name(tmp_path, doc_data):
    path = tmp_path / "s.curved.json"
    path.write_text("old")
    path.chmod(0o600)
    planted = tmp_path / "victim"
    planted.write_text("keep")
    os.symlink(planted, f"{path}.tmp-{os.getpid()}")  # the old predictable name
    save_document(Document.from_data(doc_data), path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert planted.read_text() == "keep"
    assert Document.from_json(path.read_text()).surfaces[0].name == "cpr"
    leftovers = {p.name for p in tmp_path.iterdir()} - {
        path.name,
        "victim",
        f"{path.name}.tmp-{os.getpid()}",
    }
    assert not leftovers


def test_save_through_a_symlink_writes_its_target(tmp_path, doc_data):
    real = tmp_path / "real.curved.json"
    real.write_text("old")
    link = tmp_path / "link.curved.json"
    link.symlink_to(real)
    save_document(Document.from_data(doc_data), link)
    assert link.is_symlink() and "napari-curved-sections" in real.read_text()


def test_a_new_file_gets_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        written = atomic_write_text(tmp_path / "n.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(written).st_mode) == 0o640
