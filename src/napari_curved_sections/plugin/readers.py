"""napari readers of real scans (NIfTI, DICOM files and series folders), display convention,
and the volume a session records.

* :func:`get_reader` (npe2 reader hook, ``File ▸ Open``, drops): :func:`read_scan` for a
  ``.nii`` / ``.nii.gz`` file, a ``.dcm`` file (an enhanced multi-frame object) or a folder
  holding DICOM files, else ``None``; what a path is, the core's
  :func:`~napari_curved_sections.io.volumes.volume_kind` says. Everything is opened by the
  core :func:`napari_curved_sections.io.open_volume`, so napari and the batch CLI see the
  same array and geometry; this module only turns volumes into layers.
* A 4D series (NIfTI or DICOM time points) is one 4D layer, frame axis first (napari's time
  slider); a colour scan (RGB / YBR DICOM, NIfTI RGB24) an ``rgb=True`` uint8 layer. A
  volume opened with a notice (uneven DICOM slice spacing) shows it once.
* Layers: lazy (dask) images with the scan's full geometry — ``scale`` = voxel size and,
  for oblique or flipped grids, ``affine`` = the direction matrix with the origin — and
  ``units="mm"``, so the scale bar says mm. One layer per DICOM series, named by its
  SeriesDescription. ``metadata["napari_curved_sections"]`` holds the role ``volume``, the
  source path and the header facts (modality, series description, voxel size, …).
* World convention: millimetres in napari's ``(z, y, x)`` order = RAS+ reversed,
  ``(S, A, R)``; a world point read backwards is the RAS point nibabel / 3D Slicer report.
  Axial display follows the radiological convention by default — anterior up, the
  patient's right on the screen's left — through the camera orientation
  (:func:`set_display_convention`, ``"neurological"`` puts the patient's right on the
  right).
* A bad file shows one error notification and adds no layer.

Self-contained: it imports the core and napari only (the plugin package may move).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._constants import METADATA_KEY, ROLE_VOLUME
from ..io.volumes import open_volumes, volume_kind
from ._util import camera_of

__all__ = [
    "CONVENTIONS",
    "DISPLAY_CONVENTION",
    "check_recorded_volume",
    "get_reader",
    "layer_geometry",
    "open_recorded_volume",
    "open_scan",
    "read_scan",
    "scan_layer_data",
    "set_display_convention",
    "volume_record",
]

#: camera orientation ``(depth, vertical, horizontal)`` of each display convention for the
#: ``(z, y, x) = (S, A, R)`` world: A up; R to the left (radiological, seen from the feet)
#: or to the right (neurological, seen from above)
CONVENTIONS = {
    "radiological": ("away", "up", "left"),
    "neurological": ("towards", "up", "right"),
}
#: applied by the reader to the current viewer when it opens a scan
DISPLAY_CONVENTION = "radiological"


# ---- reader ---------------------------------------------------------------------------
def get_reader(path):
    """npe2 reader hook: :func:`read_scan` for a NIfTI file, a DICOM file or a folder
    holding DICOM files, else None (what a path is, :func:`~..io.volumes.volume_kind` says).

    Parameters
    ----------
    path : str or list of str
        One path (a one-element list is accepted).
    """
    if isinstance(path, (list, tuple)):
        if len(path) != 1:
            path = None
        else:
            path = path[0]
    try:
        kind = volume_kind(os.fspath(path), sniff=True)
    except (TypeError, OSError):
        return None
    return read_scan if kind in ("nifti", "dicom") else None


def read_scan(path):
    """Read a NIfTI file or every series of a DICOM folder as image layer data.

    Returns
    -------
    list of (data, kwargs, "image")
        One tuple per volume (per DICOM series); ``[(None,)]`` (napari's null layer)
        when nothing could be read — an error notification says why then.
    """
    from .feedback import notify

    if isinstance(path, (list, tuple)):
        path = path[0]
    try:
        volumes = open_scan(path)
    except ValueError as exc:
        notify("error", f"Cannot open {os.path.basename(os.fspath(path))}: {exc}")
        return [(None,)]
    out, notes = [], []
    for vol, problem in volumes:
        if problem is not None:
            notes.append(problem)
            continue
        out.append(scan_layer_data(vol))
        if vol.metadata.get("notice"):
            notify("info", vol.metadata["notice"])
    for note in notes:
        notify("warning" if out else "error", note)
    if not out:
        return [(None,)]
    _apply_convention()
    return out


def open_scan(path) -> list:
    """``[(OpenedVolume or None, problem or None)]``: every volume of ``path``, whole (4D
    series included) — :func:`napari_curved_sections.io.volumes.open_volumes`.

    Raises
    ------
    ValueError
        The file (or the folder as a whole) cannot be read.
    """
    return open_volumes(path, frame="all")


def scan_layer_data(vol) -> tuple:
    """The image layer-data tuple of an :class:`~napari_curved_sections.io.OpenedVolume`."""
    meta = vol.metadata
    if meta.get("format") == "dicom":
        name = meta.get("series_description") or f"series {meta.get('series_number')}"
    else:
        name = Path(vol.source).name
        for ext in (".nii.gz", ".nii"):
            name = name.removesuffix(ext)
    kwargs = vol.layer_kwargs()
    data = vol.levels[0] if len(vol.levels) == 1 else vol.levels
    header = {k: _jsonable(v) for k, v in meta.items() if k not in ("source", "ras_affine")}
    rgb = meta.get("colour") == "rgb"
    if not rgb:
        kwargs["colormap"] = "gray"
    kwargs.update(
        name=name,
        rgb=rgb,
        multiscale=len(vol.levels) > 1,
        # (z, y, x) = (S, A, R), as every layer of the plugin; a time series' frames first
        axis_labels=("t", "z", "y", "x") if vol.time_axis else ("z", "y", "x"),
        metadata={
            METADATA_KEY: {
                "role": ROLE_VOLUME,
                "source": meta.get("path", vol.source),
                "header": header,
            }
        },
    )
    return data, kwargs, "image"


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


# ---- display convention -------------------------------------------------------------------
def set_display_convention(viewer, convention: str = "radiological") -> None:
    """Orient ``viewer``'s camera for the ``(S, A, R)`` world.

    Parameters
    ----------
    viewer : napari.Viewer
    convention : {"radiological", "neurological"}
        Radiological: anterior up and the patient's right on the screen's left (an axial
        slice seen from the feet); neurological: the patient's right on the right (seen
        from above). Coronal and sagittal slices keep superior up.
    """
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {tuple(CONVENTIONS)}, got {convention!r}")
    camera_of(viewer).orientation = CONVENTIONS[convention]


def _apply_convention() -> None:
    import napari

    from .samples import meet_current_viewer

    meet_current_viewer()  # layers the user adds next take the scan's unit
    viewer = napari.current_viewer()
    if viewer is not None and DISPLAY_CONVENTION in CONVENTIONS:
        set_display_convention(viewer, DISPLAY_CONVENTION)


# ---- sessions: the volume they record ----------------------------------------------------------
def layer_geometry(layer) -> np.ndarray:
    """The full data → world ``(z, y, x)`` 4 x 4 affine of a 3D image layer."""
    from .volume import VolumeSource

    t = VolumeSource.from_layer(layer).transform
    m = np.eye(4)
    if t["scale"] is not None:
        m[:3, :3] = np.diag(t["scale"])
        m[:3, 3] = t["translate"]
    if t["affine"] is not None:
        a = np.asarray(t["affine"], dtype=float)
        if a.shape == (3, 3):
            a = np.block([[a, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])
        m = a @ m
    return m


def volume_record(layer, document=None):
    """The :class:`~napari_curved_sections.io.document.VolumeSpec` of a volume layer, or None.

    The source is the layer's file (reader metadata or napari's ``layer.source.path``) or
    its sample (``layer.source.sample``); None when neither is known.
    """
    from ..io.provenance import volume_spec

    entry = (layer.metadata or {}).get(METADATA_KEY) or {}
    src = entry.get("source") if isinstance(entry, dict) else None
    sample = getattr(layer.source, "sample", None)
    if sample:
        src = f"sample:{sample[1]}"
    elif not (src and (src.startswith("sample:") or os.path.exists(src))):
        src = getattr(layer.source, "path", None)
    if not src:
        return None
    data = layer.data[0] if layer.multiscale else layer.data
    unit = _unit(layer)
    return volume_spec(src, layer_geometry(layer), data.shape, data.dtype, unit, document=document)


def _unit(layer):
    try:
        u = f"{layer.units[-1]:~}"
    except (TypeError, IndexError, ValueError, AttributeError):
        return None
    return None if u in ("", "px", "pixel") else u


def open_recorded_volume(viewer, spec, document=None, notes=None):
    """Add the recorded volume of a session to ``viewer``; returns its layer or None.

    ``notes`` (a list) receives what happened: opened from the path, or the path is gone.
    """
    from ..io.provenance import outside_document, resolve_source

    notes = [] if notes is None else notes
    refused = outside_document(spec, document)  # ../x, an absolute path: the user opens it
    if refused is not None:
        notes.append(refused)
        return None
    src = resolve_source(spec, document)
    if src.startswith("sample:"):
        try:
            layers = _open_sample_volume(viewer, src.removeprefix("sample:"))
        except Exception as exc:  # an unknown sample of another version
            notes.append(f"the session's volume {src!r} could not be opened: {exc}")
            return None
        notes.append(f"opened the session's volume {src!r}")
        return next((ly for ly in layers if type(ly).__name__ == "Image"), None)
    if not os.path.exists(src):
        notes.append(
            f"the session's volume {spec.source!r} is gone (looked for {src}); open it (or "
            "its copy) and the session again to rebuild the surfaces"
        )
        return None
    try:
        volumes = open_scan(src)
    except ValueError as exc:
        notes.append(f"the session's volume {src!r} could not be opened: {exc}")
        return None
    vol = next((v for v, _ in volumes if v is not None), None)
    if vol is None:
        notes.append(f"the session's volume {src!r} could not be opened")
        return None
    data, kwargs, _ = scan_layer_data(vol)
    layer = viewer.add_image(data, **kwargs)
    notes.append(f"opened the session's volume from {src}")
    return layer


def _open_sample_volume(viewer, key: str) -> list:
    """Add a sample's image and labels layers (not its curves: the session brings its own,
    and a second copy of each would only be in the way); returns the layers added.

    The layers record the sample as their source (``"sample:<key>"``), so saving the
    reopened session records it again.
    """
    from npe2 import PluginManager

    manifest = PluginManager.instance().get_manifest("napari-curved-sections")
    contrib = next((c for c in manifest.contributions.sample_data or () if c.key == key), None)
    if contrib is None:
        raise ValueError(f"unknown sample {key!r}")
    added = []
    for data, kwargs, kind in contrib.open():
        if kind not in ("image", "labels"):
            continue
        kwargs = dict(kwargs)
        meta = dict(kwargs.get("metadata") or {})
        entry = meta.get(METADATA_KEY)
        meta[METADATA_KEY] = {
            **(entry if isinstance(entry, dict) else {}),
            "source": f"sample:{key}",
        }
        kwargs["metadata"] = meta
        added.append(getattr(viewer, f"add_{kind}")(data, **kwargs))
    return added


def check_recorded_volume(viewer, doc, layer, document=None, notes=None, *, explicit=False):
    """The volume layer a session's surfaces should use, given its recorded volume.

    ``layer`` is the one picked by name (or given, ``explicit``). A layer of the recorded
    name, or given explicitly, is kept and a warning names every geometry difference from
    the record. Otherwise (no layer, or a fallback layer of another name) the recorded
    volume is opened from its path or sample; if it is gone, the fallback is kept with a
    warning naming its differences.
    """
    from ..io.provenance import geometry_differences

    notes = [] if notes is None else notes
    spec = doc.source_volume

    def differences(ly):
        data = ly.data[0] if ly.multiscale else ly.data
        return geometry_differences(
            spec, affine=layer_geometry(ly), shape=data.shape, dtype=data.dtype, units=_unit(ly)
        )

    def warn(ly):
        diff = differences(ly)
        if diff:
            notes.append(
                f"volume {ly.name!r} differs from the session's volume {spec.source!r}: "
                + "; ".join(diff)
            )
        return ly

    if layer is not None and (explicit or layer.name == doc.volume):
        return warn(layer)
    if layer is not None and not differences(layer):
        return layer
    opened = open_recorded_volume(viewer, spec, document, notes)
    if opened is not None:
        # the fallback note of the name lookup no longer applies
        notes[:] = [n for n in notes if "of the session is not open" not in n]
        return opened
    return warn(layer) if layer is not None else None
