"""A colour (RGB) variant of the phantom, coloured like a cryosection from its labels.

The thesis's data are the Visible Human colour cryosections: tissue photographed in the
frozen block, with its blue embedding gel around the body. Here each structure gets a
cryosection-like base colour (:data:`LABEL_COLOURS`) shaded by the phantom's own CT value
at the voxel (so bone cortex, cancellous bone and the noise show as texture)::

    rgb = rint(LABEL_COLOURS[label] * (0.8 + 0.2 * clip((hu + 1000) / 2500, 0, 1)))

as uint8 ``(Z, Y, X, 3)``, lazily per chunk from the CT and label levels. The same formula
on arbitrary points is :func:`evaluate_rgb`.
"""

from __future__ import annotations

import dask.array as da
import numpy as np

from .phantom import Phantom, evaluate_hu, evaluate_labels

__all__ = ["LABEL_COLOURS", "colour_levels", "evaluate_rgb"]

#: Base colour (R, G, B) of each label id, as the structures look in a cryosection.
LABEL_COLOURS: dict[int, tuple[int, int, int]] = {
    0: (38, 62, 120),  # blue embedding gel
    1: (214, 160, 124),  # skin, fat and muscle: pinkish beige
    2: (176, 104, 112),  # lung: pink
    3: (232, 214, 170),  # vertebrae: ivory
    4: (236, 220, 180),  # ribs
    5: (228, 208, 168),  # sternum
    6: (120, 18, 28),  # aorta: dark (frozen) blood
    7: (140, 32, 42),  # branch vessels
    8: (240, 226, 190),  # mandible
    9: (250, 246, 230),  # teeth: white
    10: (150, 48, 42),  # heart: red-brown muscle
    11: (206, 196, 164),  # spinal canal: cord and CSF
    12: (70, 44, 50),  # airway: dark lumen
}

_LUT = np.zeros((256, 3), np.float64)
for _k, _c in LABEL_COLOURS.items():
    _LUT[_k] = _c


def _colour(hu: np.ndarray, labels: np.ndarray) -> np.ndarray:
    shade = 0.8 + 0.2 * np.clip((hu.astype(np.float64) + 1000.0) / 2500.0, 0.0, 1.0)
    return np.rint(_LUT[labels] * shade[..., None]).astype(np.uint8)


def evaluate_rgb(points) -> np.ndarray:
    """The colour phantom at arbitrary world points ``(..., 3)`` (mm): uint8 ``(..., 3)``."""
    return _colour(evaluate_hu(points), evaluate_labels(points))


def colour_levels(phantom: Phantom) -> list:
    """The colour volume of every pyramid level of ``phantom``: lazy uint8 ``(Z, Y, X, 3)``."""
    out = []
    for hu, lab in zip(phantom.levels, phantom.labels, strict=True):
        out.append(
            da.map_blocks(
                _colour,
                hu,
                lab,
                new_axis=3,
                chunks=(*hu.chunks, (3,)),
                dtype=np.uint8,
                meta=np.empty((0, 0, 0, 0), np.uint8),
            )
        )
    return out
