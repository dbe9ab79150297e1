"""The built-in sample volumes ``sample:NAME`` (the procedural phantom of :mod:`..sample_data`)."""

from __future__ import annotations

import numpy as np

from .opened import OpenedVolume

__all__ = ["SAMPLES", "open_sample"]

SAMPLES = ("sample:phantom_small", "sample:phantom_large", "sample:phantom_colour")


def open_sample(spec: str) -> OpenedVolume:
    """The phantom ``spec`` (one of :data:`SAMPLES`), lazily generated, in mm."""
    from ...sample_data import make_phantom

    if spec not in SAMPLES:
        raise ValueError(f"unknown sample {spec!r}; choose one of {', '.join(SAMPLES)}")
    colour = spec == "sample:phantom_colour"
    ph = make_phantom("small" if colour else spec.split("_")[-1])
    if colour:
        from ...sample_data.colour import colour_levels

        levels = colour_levels(ph)
    else:
        levels = list(ph.levels)
    return OpenedVolume(
        levels,
        np.asarray(ph.scale, float),
        np.asarray(ph.translate, float),
        "mm",
        spec,
        metadata={
            "format": "sample",
            "sample": spec.removeprefix("sample:"),
            "modality": "cryosection-like RGB" if colour else "CT",
        },
    )
