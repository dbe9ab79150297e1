"""Issue 16: the command line's own failures are one line (an unknown sub-command,
Ctrl-C while the command imports)."""

import os
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"


# ---- the viewer command (the display probe: tests/plugin/test_app_display.py) ---------------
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


def test_unknown_sub_command_is_one_line():
    proc = _app("flaten", "doc.json")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "flaten" in lines[0]


# Ctrl-C arriving mid-import, deterministically: when the package's imports reach scipy
_CTRL_C_AT_SCIPY = (
    "class CtrlC:\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        if name == 'scipy':\n"
    "            raise KeyboardInterrupt\n"
    "sys.meta_path.insert(0, CtrlC())\n"
)


def test_ctrl_c_while_the_command_imports_is_one_line(tmp_path):
    # a console-script shim (same file name as the installed one), interrupted mid-import
    shim = tmp_path / "napari-curved-sections"
    shim.write_text(
        "import sys\n" + _CTRL_C_AT_SCIPY + "from napari_curved_sections.plugin.app import main\n"
        "sys.exit(main())\n"
    )
    proc = subprocess.run(
        [sys.executable, str(shim), "flatten", "x", "y", "--out", "z"],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines() == ["error: interrupted"]


def test_ctrl_c_during_an_interactive_import_still_raises(tmp_path):
    script = (
        "import sys\n"
        + _CTRL_C_AT_SCIPY
        + "import napari_curved_sections as ncs\n"
        + "try:\n    ncs.flatten_parallel  # loads the numerical stack (names load on use)\n"
        + "except KeyboardInterrupt:\n    print('raised')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.stdout.strip() == "raised", proc.stderr[-2000:]
