"""The viewer command probes the display before Qt starts: one clear line, never SIGABRT."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from napari_curved_sections.plugin.app import display_reachable, no_display, qt_platforms

SRC = Path(__file__).resolve().parents[2] / "src"
linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11/Wayland platforms")


def _app(*args, **env_extra):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.pop("QT_QPA_PLATFORM", None)
    env.update(PYTHONPATH=str(SRC), **env_extra)
    return subprocess.run(
        [sys.executable, "-m", "napari_curved_sections.plugin.app", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _free_display() -> str:
    n = 987
    while os.path.exists(f"/tmp/.X11-unix/X{n}"):
        n += 1
    return f":{n}"


@linux
def test_viewer_without_a_display_exits_2_with_one_line():
    proc = _app()
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0] and "--screenshot PATH" in lines[0]
    assert "scripts/dev.sh demo" in lines[0]


@linux
@pytest.mark.parametrize(
    ("env", "expect"),
    [
        ({"DISPLAY": "DEAD"}, "the X display DISPLAY="),
        ({"WAYLAND_DISPLAY": "wayland-987"}, "the Wayland compositor WAYLAND_DISPLAY="),
        ({"QT_QPA_PLATFORM": "bogus", "DISPLAY": "LIVE"}, "names no Qt platform"),
        ({"QT_QPA_PLATFORM": "wayland", "DISPLAY": "LIVE"}, "WAYLAND_DISPLAY"),
    ],
)
def test_a_dead_display_or_bogus_platform_is_one_line_not_sigabrt(env, expect, tmp_path):
    live = os.environ.get("DISPLAY")  # pytest-xvfb's server
    if "LIVE" in env.values() and not (live and display_reachable("x11", live)):
        pytest.skip("no live X server in this test run")
    env = {
        k: (_free_display() if v == "DEAD" else live if v == "LIVE" else v) for k, v in env.items()
    }
    proc = _app(XDG_RUNTIME_DIR=str(tmp_path), **env)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("error: ") and expect in lines[0], lines


@linux
def test_no_display_check():
    up = lambda kind, value, env: True  # noqa: E731
    down = lambda kind, value, env: False  # noqa: E731
    assert no_display({}, reachable=up) is not None
    assert no_display({"DISPLAY": ":0"}, reachable=up) is None
    assert no_display({"WAYLAND_DISPLAY": "wayland-0"}, reachable=up) is None
    assert "does not answer" in no_display({"DISPLAY": ":0"}, reachable=down)
    both = no_display({"DISPLAY": ":0", "WAYLAND_DISPLAY": "w"}, reachable=down)
    assert "DISPLAY=':0'" in both and "WAYLAND_DISPLAY='w'" in both
    assert no_display({"DISPLAY": ":0", "QT_QPA_PLATFORM": "xcb"}, reachable=up) is None
    assert no_display({"DISPLAY": ":0", "QT_QPA_PLATFORM": "wayland;xcb"}, reachable=up) is None
    for platform in ("offscreen", "minimal"):  # napari draws nothing there: refused
        msg = no_display({"DISPLAY": ":0", "QT_QPA_PLATFORM": platform}, reachable=up)
        assert msg is not None and platform in msg and "xvfb-run" in msg
    assert {"xcb", "wayland", "offscreen"} <= qt_platforms()


@linux
def test_display_reachable_on_live_and_dead_servers(tmp_path):
    import socket

    live = os.environ.get("DISPLAY")
    if live:
        assert display_reachable("x11", live)
    assert not display_reachable("x11", _free_display())
    assert not display_reachable("x11", "nonsense")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(tmp_path / "wayland-1"))
    sock.listen(1)
    try:
        env = {"XDG_RUNTIME_DIR": str(tmp_path)}
        assert display_reachable("wayland", "wayland-1", env)
        assert not display_reachable("wayland", "wayland-2", env)
    finally:
        sock.close()
