"""Every notification of the plugin goes through ``feedback.notify`` (issue 22): its first
line says the whole thing (``headline``), whatever module raises it."""

import ast
import pathlib

import napari_curved_sections.plugin as plugin

PLUGIN_DIR = pathlib.Path(plugin.__file__).parent


def test_no_module_but_feedback_calls_napari_show_functions():
    direct = []
    for path in PLUGIN_DIR.rglob("*.py"):
        if path.name == "feedback.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module == "napari.utils.notifications":
                direct += [f"{path.name}: import {a.name}" for a in node.names]
            elif isinstance(node, ast.Attribute) and node.attr.startswith("show_"):
                if node.attr in ("show_error", "show_warning", "show_info"):
                    direct.append(f"{path.name}: .{node.attr}")
    assert direct == []


def test_a_long_error_reaches_napari_with_a_whole_first_line(notifications):
    from napari_curved_sections.plugin.feedback import HEADLINE, notify

    notify(
        "error",
        "Cannot open session: the recorded volume 'ct.nii.gz' is missing (looked in /data)",
    )
    (message,) = notifications["error"]
    first, *rest = message.split("\n")
    assert first == "Cannot open session" and len(first) <= HEADLINE
    assert rest == ["the recorded volume 'ct.nii.gz' is missing (looked in /data)"]
