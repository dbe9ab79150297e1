import os

# napari cannot render with Qt's offscreen platform on these machines (HEADLESS.md): the
# GUI tests always use the X server pytest-xvfb starts, whatever the shell set
os.environ.pop("QT_QPA_PLATFORM", None)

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
