import os

# napari cannot render with Qt's offscreen platform on these machines (HEADLESS.md): the
# GUI tests always use the X server pytest-xvfb starts, whatever the shell set
os.environ.pop("QT_QPA_PLATFORM", None)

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
