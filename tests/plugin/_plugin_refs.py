"""Shared helpers of the plugin tests (imported by name: tests are not a package)."""

import numpy as np

from napari_curved_sections.plugin import viewer_api as api

#: synthetic volume: smooth + noise, anisotropic voxels, offset origin
SCALE = (2.0, 1.0, 1.25)
TRANSLATE = (5.0, -3.0, 2.0)
SLICE_Z = 31.0


def make_volume(shape=(30, 40, 48), seed=0):
    rng = np.random.default_rng(seed)
    z, y, x = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    smooth = 50 * np.sin(z / 5.0) + 2.0 * y + 0.5 * x
    return (smooth + rng.normal(0, 5, shape)).astype(np.float32)


def coons_sheet(viewer, vol):
    """A Coons surface "sheet" over four wavy marker curves ``k0`` … ``k3`` (z = 15 … 45)."""
    layers = []
    for i, z in enumerate((15.0, 25.0, 35.0, 45.0)):
        x = np.linspace(10.0, 50.0, 6)
        pts = np.stack([np.full_like(x, z), 15.0 + 5.0 * np.sin(x / 8.0 + i), x], 1)
        layers.append(api.add_marker_curve(viewer, pts, name=f"k{i}"))
    return api.add_coons_surface(viewer, layers, vol, name="sheet")


def threads_of_calls(monkeypatch, owner, name):
    """Wrap ``owner.<name>`` so each call records the thread it ran on; returns that list
    (to check a job ran in a worker: ``threads[0] is not threading.main_thread()``)."""
    import threading

    threads = []
    real = getattr(owner, name)

    def spy(*args, **kwargs):
        threads.append(threading.current_thread())
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, name, spy)
    return threads
