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
    from .samples import wait_for_sample

    wait_for_sample(viewer)  # its curves and labels come one per event-loop turn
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
    ctl.wait(600)  # the widget renders in a worker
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
        from ._qt.events import process_events

        for _ in range(5):
            process_events()
        viewer.screenshot(args.screenshot, canvas_only=False, flash=False)
        viewer.close()
        print(f"screenshot written to {args.screenshot}")
        return 0
    napari.run()
    return 0


#: Qt's platform plugins (``QT_QPA_PLATFORM``) when the Qt binding's folder cannot be read.
_KNOWN_PLATFORMS = frozenset(
    "xcb wayland wayland-egl eglfs linuxfb vnc offscreen minimal minimalegl vkkhrdisplay".split()
)
_XDG_SESSION = "XDG_SESSION_TYPE"


def no_display(environ=None, *, reachable=None) -> str | None:
    """Why no window can open here (one line), or None when a display is available.

    Probed before Qt starts, because Qt aborts the process (SIGABRT) when its platform
    cannot start: on Linux/BSD the X11 display (``DISPLAY``) or Wayland compositor
    (``WAYLAND_DISPLAY``) must accept a connection, and ``QT_QPA_PLATFORM`` must name a Qt
    platform that exists. Qt's ``offscreen`` / ``minimal`` platforms start but napari draws
    nothing with them (blank screenshots on these machines), so they are refused too,
    with the Xvfb command to use instead.

    Parameters
    ----------
    environ : mapping, optional
        Default ``os.environ``.
    reachable : callable, optional
        ``reachable(kind, value, environ) -> bool`` for ``kind`` ``"x11"`` or
        ``"wayland"``; default :func:`display_reachable` (a socket connection).
    """
    env = os.environ if environ is None else environ
    reachable = display_reachable if reachable is None else reachable
    if not sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return None
    hint = "run under xvfb-run -a with --screenshot PATH, or `bash scripts/dev.sh demo`"
    wanted = [p.split(":")[0].strip() for p in env.get("QT_QPA_PLATFORM", "").split(";")]
    wanted = [p for p in wanted if p]
    for platform in wanted:
        if platform in ("offscreen", "minimal"):
            return (
                f"QT_QPA_PLATFORM={platform}: napari renders nothing on Qt's {platform} "
                "platform; unset it and run under xvfb-run -a (with --screenshot PATH), or "
                "`bash scripts/dev.sh demo`"
            )
    if wanted:
        known = qt_platforms()
        if not any(p in known for p in wanted):
            return (
                f"QT_QPA_PLATFORM={env['QT_QPA_PLATFORM']!r} names no Qt platform (this Qt "
                f"has {', '.join(sorted(known))}); unset it or set it to xcb or wayland"
            )
        if any(p in ("vnc", "eglfs", "linuxfb", "vkkhrdisplay", "minimalegl") for p in wanted):
            return None
    x11, wayland = env.get("DISPLAY"), env.get("WAYLAND_DISPLAY")
    x_ok = bool(x11) and reachable("x11", x11, env)
    w_ok = bool(wayland) and reachable("wayland", wayland, env)
    need = [p for p in wanted if p in ("xcb", "wayland", "wayland-egl")]
    if need:  # Qt tries the listed platforms in order
        if any((x_ok if p == "xcb" else w_ok) for p in need):
            return None
    elif x_ok or w_ok:
        return None
    if not x11 and not wayland:
        return f"no display (DISPLAY is not set); {hint}"
    dead = []
    if x11 and not x_ok:
        dead.append(f"the X display DISPLAY={x11!r} does not answer")
    if wayland and not w_ok:
        dead.append(f"the Wayland compositor WAYLAND_DISPLAY={wayland!r} does not answer")
    if not dead:  # reachable, but not by the platform QT_QPA_PLATFORM asks for
        var = "DISPLAY (X11)" if "xcb" in need else "WAYLAND_DISPLAY (a Wayland compositor)"
        dead.append(f"QT_QPA_PLATFORM={env['QT_QPA_PLATFORM']!r} needs {var}, which is not set")
    return f"no display: {'; '.join(dead)}; {hint}"


def qt_platforms() -> frozenset:
    """The platform plugins of the installed Qt binding (without importing Qt)."""
    import importlib.util
    from pathlib import Path

    for binding, sub in (("PyQt6", "Qt6"), ("PySide6", "Qt"), ("PyQt5", "Qt5"), ("PySide2", "Qt")):
        try:
            spec = importlib.util.find_spec(binding)
        except (ImportError, ValueError):
            continue
        if spec is None or not spec.submodule_search_locations:
            continue
        folder = Path(next(iter(spec.submodule_search_locations))) / sub / "plugins" / "platforms"
        names = {
            p.name.split(".")[0][len("libq") :] if p.name.startswith("libq") else p.stem[1:]
            for p in folder.glob("*q*.*")
        }
        if names:
            return frozenset(names)
    return _KNOWN_PLATFORMS


def display_reachable(kind: str, value: str, environ=None, timeout: float = 2.0) -> bool:
    """Does the X11 display or Wayland compositor ``value`` accept a connection?

    X11: ``[host]:N[.S]`` — the local socket ``/tmp/.X11-unix/XN`` (also Linux's abstract
    one) or TCP port ``6000 + N`` on ``host``; Wayland: the socket ``value`` (absolute) or
    ``$XDG_RUNTIME_DIR/value``. Only a connection is made: nothing is sent.
    """
    import socket

    env = os.environ if environ is None else environ
    paths, tcp = [], None
    if kind == "wayland":
        runtime = env.get("XDG_RUNTIME_DIR", "")
        paths.append(value if value.startswith("/") else os.path.join(runtime, value))
    else:
        host, sep, rest = value.rpartition(":")
        if not sep:
            return False
        number = rest.split(".")[0]
        if not number.isdigit():
            return False
        if host.startswith("/"):  # macOS-style launchd socket path
            paths.append(value)
        elif host in ("", "unix"):
            paths += [f"\0/tmp/.X11-unix/X{number}", f"/tmp/.X11-unix/X{number}"]
        else:
            tcp = (host, 6000 + int(number))
    for path in paths:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.settimeout(timeout)
        try:
            sock.connect(path)  # a leading NUL: Linux's abstract socket namespace
            return True
        except OSError:
            continue
        finally:
            sock.close()
    if tcp is not None:
        try:
            socket.create_connection(tcp, timeout=timeout).close()
            return True
        except OSError:
            return False
    return False


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
