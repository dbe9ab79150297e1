"""Shared helpers of the plugin tests (imported by name: tests are not a package)."""

import numpy as np

#: synthetic volume: smooth + noise, anisotropic voxels, offset origin
SCALE = (2.0, 1.0, 1.25)
TRANSLATE = (5.0, -3.0, 2.0)
SLICE_Z = 31.0


def make_volume(shape=(30, 40, 48), seed=0):
    rng = np.random.default_rng(seed)
    z, y, x = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    smooth = 50 * np.sin(z / 5.0) + 2.0 * y + 0.5 * x
    return (smooth + rng.normal(0, 5, shape)).astype(np.float32)
