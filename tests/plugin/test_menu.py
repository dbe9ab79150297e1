"""The Plugins menu as a person uses it: each *Plugins ▸ Curved Sections* entry is a real
``QAction`` of napari's menu bar, triggered.

``add_plugin_dock_widget`` takes another path through napari than the menu does (the menu
checks what kind of object the contribution is), so these tests click the menu itself. They
run in a subprocess: a contribution napari refuses can abort the process (SIGABRT), which
must fail the test, not end the test run.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from napari_curved_sections.plugin._qt.panel import ENTRIES, TABS

_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import napari
    from qtpy.QtWidgets import QApplication
    from napari_curved_sections.plugin import first_use
    from napari_curved_sections.plugin._qt.panel import CurvedSectionsPanel

    first_use._state["disabled"] = True  # no background compile in this short process
    names = json.loads(sys.argv[1])
    viewer = napari.Viewer(show=True)
    viewer.window.resize(1600, 1000)
    viewer.add_image(np.zeros((8, 16, 16), np.float32), name="vol")
    bar = viewer.window._qt_window.menuBar()

    def submenu(menu_actions, title):
        for action in menu_actions:
            if action.text().replace("&", "") == title and action.menu() is not None:
                return action.menu()
        raise SystemExit(f"no menu {title!r} in {[a.text() for a in menu_actions]}")

    plugins = submenu(bar.actions(), "Plugins")
    plugins.aboutToShow.emit()  # napari fills some menus when they open
    ours = submenu(plugins.actions(), "Curved Sections")
    ours.aboutToShow.emit()
    actions = {a.text().replace("&&", "&"): a for a in ours.actions()}
    for name in names:
        if name not in actions:
            raise SystemExit(f"no entry {name!r} in {sorted(actions)}")
        actions[name].trigger()
        for _ in range(5):
            QApplication.processEvents()
        docks = [
            d for d in viewer.window._wrapped_dock_widgets.values()
            if isinstance(d.widget(), CurvedSectionsPanel)
        ]
        panels = {id(d.widget()) for d in docks}
        panel = docks[0].widget() if docks else None
        print(json.dumps({
            "entry": name,
            "docks": len(docks),
            "panels": len(panels),
            "visible": bool(panel is not None and panel.isVisible()),
            "tab": panel.tabs.tabText(panel.tabs.currentIndex()) if panel else None,
            "current_is_page": bool(panel is not None and panel.current is panel.page(name)),
        }), flush=True)
    viewer.close()
    """
)


def _click(names, timeout=240):
    proc = subprocess.run(
        [sys.executable, "-c", _SCRIPT, json.dumps(names)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONFAULTHANDLER": "1"},
    )
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr[-4000:]}"
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert [r["entry"] for r in rows] == names, proc.stdout + proc.stderr[-2000:]
    return rows


def test_every_menu_entry_opens_the_panel_at_its_tab():
    names = list(ENTRIES)
    for row in _click(names):
        tab, _ = ENTRIES[row["entry"]]
        assert tab in TABS
        assert row == {
            "entry": row["entry"],
            "docks": 1,  # the panel moved into the new entry's dock; the old one is gone
            "panels": 1,
            "visible": True,
            "tab": tab,
            "current_is_page": True,
        }


@pytest.mark.parametrize("order", [["Coons surface", "Flatten surface", "Coons surface"]])
def test_menu_entries_reopen_the_same_panel(order):
    rows = _click(order)
    assert [r["tab"] for r in rows] == [ENTRIES[n][0] for n in order]
    assert all(r["docks"] == 1 and r["visible"] for r in rows)
