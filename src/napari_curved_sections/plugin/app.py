"""The ``napari-curved-sections`` command: the demo viewer and the batch ``flatten``.

``napari-curved-sections`` (or ``napari-curved-sections view``) opens napari on the
embedded CT phantom with its marker curves, a ruled surface along the aorta and a Coons
surface through the chest-wall curves, textured from the CT, and the plugin's widgets
docked. ``--screenshot PATH`` renders the window to a PNG and exits (works headless under
``xvfb-run -a``); ``--large`` opens the 11 GB-virtual pyramid instead of the small volume.

Layout: one 3D canvas showing the slice *and* the surfaces together — the CT is drawn as
a plane (napari's ``depiction="plane"``) at the current axial slice, inside the scene
with the curves and surfaces. Shift-drag moves the plane; the plane and the z slider of
the 2D view stay in step, so switching to 2D (to click marker points) shows the same
slice, with the curves' crossings marked.

Subcommands are argparse sub-parsers: ``view`` (the default) and ``flatten`` (batch
export without a GUI, :mod:`napari_curved_sections.cli`).
"""

from __future__ import annotations

import argparse
import os
import sys
import types

__all__ = ["build_demo", "main"]

_PLUGIN = "napari-curved-sections"
_COONS = ("coons_1 curve", "coons_2 curve", "coons_3 curve", "coons_4 curve")
# axial plane of the demo (world z, mm): through the chest wall and the aortic arch
_DEMO_Z = 235.0


def _parser() -> argparse.ArgumentParser:
    view = argparse.ArgumentParser(add_help=False)
    view.add_argument("--large", action="store_true", help="open the large (11 GB) phantom")
    view.add_argument("--screenshot", metavar="PATH", help="render the window to PATH and exit")
    view.add_argument(
        "--size",
        default="1600x1000",
        metavar="WxH",
        help="window size for the screenshot (default 1600x1000)",
    )
    view.add_argument("--no-surfaces", action="store_true", help="open the sample only")
    from ..cli import add_flatten_parser, one_line_error

    parser = argparse.ArgumentParser(
        prog=_PLUGIN,
        description="Curved sections and surface flattening in napari: the demo viewer.",
        parents=[view],
    )
    parser.error = types.MethodType(one_line_error, parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    view_cmd = sub.add_parser(
        "view", parents=[view], help="open the viewer on the sample (the default command)"
    )
    view_cmd.error = types.MethodType(one_line_error, view_cmd)

    add_flatten_parser(sub)
    return parser


def build_demo(viewer, *, large: bool = False, surfaces: bool = True, wait: bool = True):
    """Fill ``viewer`` with the demo: sample, curves, ruled + Coons surfaces, widgets.

    Parameters
    ----------
    viewer : napari.Viewer
    large : bool
        Open the large phantom (surfaces textured asynchronously).
    surfaces : bool
        Build the two example surfaces.
    wait : bool
        With ``large``, wait until the textures are in.

    Returns
    -------
    dict
        ``{"ruled": SurfaceLink, "coons": SurfaceLink}`` (empty without surfaces).
    """
    from . import viewer_api as api

    viewer.open_sample(_PLUGIN, "phantom_large" if large else "phantom_small")
    ct = viewer.layers["phantom CT"]
    api.curve_manager(viewer)
    out = {}
    if surfaces:
        out["ruled"] = api.add_ruled_surface(
            viewer, "aorta curve", ct, width=50.0, theta=0.0, asynchronous=large
        )
        out["coons"] = api.add_coons_surface(
            viewer, list(_COONS), ct, name="chest wall (Coons)", asynchronous=large
        )
        if large and wait:
            for link in out.values():
                link.wait(120.0)
    _dock_widgets(viewer, ct, out)
    _show_slice_in_3d(viewer, ct)
    if "coons" in out:
        _open_flat_view(viewer, out["coons"])
    return out


def _open_flat_view(viewer, link) -> None:
    """Show the Coons surface's flat view (parallel planes) from the panel's Flatten tab."""
    import numpy as np

    _, panel = viewer.window.add_plugin_dock_widget(_PLUGIN, "Flatten surface")
    widget = panel.flatten_widget
    widget.surface.reset_choices()
    widget.surface.value = link.layer
    ctl = widget.flatten()
    img = ctl.result.image
    centre = ctl.anchor + img.origin + 0.5 * np.asarray(img.shape) * img.pixel_size
    ctl.pick_flat(centre)
    viewer.status = ctl.status_at(centre)


def _dock_widgets(viewer, ct, links) -> None:
    _, panel = viewer.window.add_plugin_dock_widget(_PLUGIN, "Ruled surface")
    ruled, coons = panel.ruled, panel.coons
    ruled["curve"].value = viewer.layers["aorta curve"]
    ruled["volume"].value = ct
    ruled["width"].value = 50.0
    coons["curves"].value = [viewer.layers[n] for n in _COONS]
    coons["volume"].value = ct
    link = links.get("coons")
    if link is not None:
        flipped = [
            c.name
            for c, r in zip(link.curve_layers, link.result.surface.reversed, strict=True)
            if r
        ]
        panel.coons_report.setText(
            f"{link.result.surface.n_patches} patch(es); "
            + (f"reversed {', '.join(flipped)}" if flipped else "no curve reversed")
        )


def _show_slice_in_3d(viewer, ct) -> None:
    """3D view with the CT as the current axial slice, camera from above the slice."""
    import numpy as np

    viewer.dims.ndisplay = 3
    ct.depiction = "plane"
    ct.rendering = "translucent"
    z_axis = viewer.dims.ndim - 3
    centre = np.asarray(ct.data_to_world(np.asarray(ct.data.shape[-3:]) / 2.0))
    world = np.array([_DEMO_Z, centre[-2], centre[-1]])
    ct.plane.normal = (1.0, 0.0, 0.0)
    ct.plane.position = tuple(ct.world_to_data(world)[-3:])
    viewer.dims.set_point(z_axis, _DEMO_Z)
    _link_plane_and_slider(viewer, ct)
    viewer.layers["phantom labels"].visible = False
    viewer.layers.selection.active = viewer.layers["aorta curve"]
    viewer.layers["aorta curve"].mode = "select"
    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera
    # from above (looking down z, about 50° from the axial plane) so the CT slice shows
    # its anatomy face-on with the surfaces rising out of it (a grazing view hides it)
    viewer.reset_view()
    camera.set_view_direction((-1.2, 0.8, -0.25), (0.6, 1.0, 0.0))
    camera.zoom *= 0.85  # the oblique slice is wider than the box reset_view fits


def _link_plane_and_slider(viewer, ct) -> None:
    """Keep the CT plane (3D) and the z slider (2D) on the same slice."""
    import numpy as np

    z_axis = viewer.dims.ndim - 3

    def on_ndisplay(event=None):
        if ct.depiction != "plane":
            return
        if viewer.dims.ndisplay == 2:
            world = ct.data_to_world(np.asarray(ct.plane.position))
            viewer.dims.set_point(z_axis, float(np.asarray(world)[-3]))
        else:
            pos = np.asarray(ct.plane.position, dtype=float)
            data = np.asarray(ct.world_to_data(viewer.dims.point))
            pos[-3] = data[-3]
            ct.plane.position = tuple(pos)

    viewer.dims.events.ndisplay.connect(on_ndisplay)


def main(argv=None) -> int:
    """Entry point of the ``napari-curved-sections`` console script.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    try:
        return _main(argv)
    except KeyboardInterrupt:  # e.g. Ctrl-C while napari is still importing
        sys.stderr.write("error: interrupted\n")
        return 130


def _main(argv) -> int:
    args = _parser().parse_args(argv)
    if args.command == "flatten":  # batch: no napari import
        return args.func(args)
    missing = no_display()
    if missing:
        sys.stderr.write(f"error: {missing}\n")
        return 2
    import napari

    viewer = napari.Viewer(title="napari-curved-sections — CT phantom", show=True)
    try:
        width, height = (int(s) for s in args.size.lower().split("x"))
    except ValueError:
        raise SystemExit(f"--size must look like 1600x1000, got {args.size!r}") from None
    viewer.window.resize(width, height)
    build_demo(viewer, large=args.large, surfaces=not args.no_surfaces)
    if args.screenshot:
        from qtpy.QtWidgets import QApplication

        for _ in range(5):
            QApplication.processEvents()
        viewer.screenshot(args.screenshot, canvas_only=False, flash=False)
        viewer.close()
        print(f"screenshot written to {args.screenshot}")
        return 0
    napari.run()
    return 0


def no_display(environ=None) -> str | None:
    """Why no window can open here (one line), or None when a display is available.

    On Linux/BSD Qt needs an X11 or Wayland display; without one it aborts the process
    (SIGABRT). Qt's ``offscreen`` / ``minimal`` platforms (``QT_QPA_PLATFORM``) start but
    napari draws nothing with them (blank screenshots on these machines), so they are
    refused too, with the Xvfb command to use instead.
    """
    env = os.environ if environ is None else environ
    if not sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return None
    platform = env.get("QT_QPA_PLATFORM", "").split(":")[0]
    if platform in ("offscreen", "minimal"):
        return (
            f"QT_QPA_PLATFORM={platform}: napari renders nothing on Qt's {platform} "
            "platform; unset it and run under xvfb-run -a (with --screenshot PATH), or "
            "`bash scripts/dev.sh demo`"
        )
    if env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"):
        return None
    if platform in ("vnc", "eglfs"):
        return None
    return (
        "no display (DISPLAY is not set); run under xvfb-run -a with --screenshot PATH, or "
        "`bash scripts/dev.sh demo`"
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
