"""The main job: the demo renders non-blank, surfaces visible; --screenshot writes a PNG."""

import numpy as np

from napari_curved_sections.plugin.app import _parser, build_demo, main


def test_demo_3d_view_is_not_blank_and_shows_surfaces(viewer):
    links = build_demo(viewer)
    assert set(links) == {"ruled", "coons"}
    assert viewer.dims.ndisplay == 3
    for link in links.values():
        assert link.layer.visible and np.isfinite(link.layer.vertex_values).all()
        assert link.result.mask.mean() > 0.9  # textured from inside the CT
    shot = viewer.screenshot(canvas_only=True, flash=False)[..., :3].astype(float)
    assert shot.std() > 20
    for link in links.values():
        link.layer.visible = False
    bare = viewer.screenshot(canvas_only=True, flash=False)[..., :3].astype(float)
    changed = np.abs(shot - bare).max(axis=-1) > 10
    assert changed.mean() > 0.02  # the surfaces cover a visible part of the canvas


def test_main_screenshot_writes_png(tmp_path):
    from PIL import Image

    out = tmp_path / "shot.png"
    assert main(["--screenshot", str(out), "--size", "800x600", "--no-surfaces"]) == 0
    img = np.asarray(Image.open(out).convert("RGB"), dtype=float)
    assert img.shape[0] >= 500 and img.shape[1] >= 700
    assert img.std() > 10


def test_parser_has_subcommands():
    args = _parser().parse_args(["view", "--large"])
    assert args.command == "view" and args.large
    assert _parser().parse_args([]).command is None
