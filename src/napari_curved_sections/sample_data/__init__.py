"""Embedded sample data: a procedural, lazily generated thorax/head CT phantom.

Pure numpy/dask; nothing here imports napari. The napari sample-data contributions are in
``_contrib`` (plain LayerDataTuples).
"""

from .phantom import LABEL_NAMES, Phantom, evaluate_hu, evaluate_labels, make_phantom

__all__ = ["LABEL_NAMES", "Phantom", "evaluate_hu", "evaluate_labels", "make_phantom"]
