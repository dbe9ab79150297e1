"""Surfaces from what was segmented: a labels layer, the image itself, a mesh (methods §10.1–10.2).

Console calls (:func:`add_surface_from_labels`, :func:`add_surface_from_image`,
:func:`add_surface_from_mesh`; their Surfaces-tab forms are in ``_qt/sheet_widgets``). The
first two build the core height-field surface from the layer's data in its world transform
(chunked data is read column-wise, only the chunks the surface needs) and texture it from a
volume layer like the curve-based surfaces (a regular ``(u, v)`` grid at the volume's voxel
spacing, sampled by the core); the third takes a napari Surface layer's triangles (mapped to
world by the layer's transform) as a :class:`~napari_curved_sections.geometry.MeshSurface` —
a disk, checked once — and textures its own vertices. Each registers a :class:`SheetLink` so
the Flatten tab, the flat canvas and picking treat it as any other surface: flattening (a
mesh by parallel or radial planes; its flat image rasterizes the flattened triangles, each
pixel a barycentric 3D point), distortion, measurement in the layer's units, 3D ↔ flat links.
Faces over holes (columns where the sheet was not found) are left out of the 3D layer:
nothing there is invented.

The layer's metadata holds the source layer and parameters under :data:`SHEET_KEY`;
:func:`rebuild_sheet` makes the surface again from them.
"""

from enum import Enum

import numpy as np

from .._constants import METADATA_KEY
from ._util import find_layer, unwrap
from .state import state_of

__all__ = [
    "SHEET_KEY",
    "Axis",
    "Method",
    "SheetLink",
    "Side",
    "add_sheet",
    "add_surface_from_image",
    "add_surface_from_labels",
    "add_surface_from_mesh",
    "label_value",
    "mesh_from_layer",
    "rebuild_sheet",
    "sheet_entry",
]

#: Layer metadata key of a height-field surface's source and parameters.
SHEET_KEY = f"{METADATA_KEY}-sheet"


class Axis(Enum):
    """The axis the sheet is seen along."""

    z = 0
    y = 1
    x = 2


class Side(Enum):
    """Which boundary of the label: entered from index 0 (low) or from the end (high)."""

    low = "low"
    high = "high"


class Method(Enum):
    """How the sheet is found in the image."""

    max = "max"
    mincost = "mincost"


class SheetLink:
    """The link of a height-field surface layer to its source and texture volume.

    Duck-types the curve surfaces' :class:`~.surfaces.SurfaceLink` where the flat views use
    it (``result``, ``layer``, ``volume_layer``, ``fill_value``, ``events``); it does not
    follow edits of the source (build again to update).
    """

    def __init__(self, viewer, kind, source_layer, volume_layer, params):
        from napari.utils.events import EmitterGroup

        self.viewer = viewer
        self.kind = kind
        self.source_layer = source_layer
        self.volume_layer = volume_layer
        self.curve_layers: list = []
        self.params = dict(params)
        self.layer = None
        self.result = None
        self.live = False
        self.busy = False  # True while the surface is built in a worker (asynchronous)
        self.error: str | None = None  # why the asynchronous build failed
        self._worker = None
        self.events = EmitterGroup(source=self, rebuilt=None, failed=None)

    def fill_value(self) -> float:
        lo = np.asarray(self.volume_layer.contrast_limits, dtype=float)
        return float(lo[0])

    def wait(self, timeout: float = 300.0) -> bool:
        """Process events until an asynchronous build has added its layer (or failed);
        True when it is on screen."""
        if self.busy:
            from ._qt.events import wait_until

            wait_until(lambda: not self.busy, timeout, nap=0.002)
        return not self.busy and self.layer is not None

    def _build_in_worker(self, job, stages, place, what: str) -> None:
        """Run ``job`` in a thread worker (its warm-up ``stages`` asked for first) and
        ``place`` its result on the UI thread; an error is one notification."""
        from .worker import SingleWorker

        def placed(out):
            try:
                place(out)
            finally:
                self.busy = False

        def failed(message):
            from .feedback import notify

            self.busy, self.error = False, message
            notify("error", f"{what} not made: {message}")
            self.events.failed(value=message)

        self.busy = True
        self._worker = SingleWorker(placed, failed, warm=lambda: stages)
        self._worker.start(job, progress=f"building {what}")

    def set_params(self, **params) -> None:  # parameters change by building again
        self.params.update(params)

    def disconnect(self) -> None:
        self.live = False

    def on_curve_changed(self, curve_layer) -> None:  # pragma: no cover - no curves
        return None

    def metadata_dict(self) -> dict:
        return {
            "version": 1,
            "kind": self.kind,
            "source_layer": self.source_layer.name,
            "volume_layer": self.volume_layer.name,
            **{k: v for k, v in self.params.items() if k != "surface"},
        }


def _transform(layer) -> dict:
    from .volume import _world_transform

    return _world_transform(layer)[0]


def _build_result(
    surface, volume_layer, resolution: float, order: int, fill_value: float, source=None
):
    """The SurfaceResult of a height field: grid mesh, texture, faces over holes dropped
    (thread-safe given ``source``, the volume layer's :class:`~.volume.VolumeSource`)."""
    from ..geometry.meshes import grid_shape_for_spacing
    from .surfaces import SurfaceInputs, SurfaceResult
    from .volume import VolumeSource

    source = VolumeSource.from_layer(volume_layer) if source is None else source
    inputs = SurfaceInputs(
        kind="sheet", curves=(), volume=source, resolution=float(resolution), order=int(order)
    )
    nu, nv = grid_shape_for_spacing(surface, inputs.spacing)
    verts, faces, uv = surface.mesh(nu, nv)
    verts = verts.astype(np.float32)
    ok = surface.mask(uv[:, 0], uv[:, 1])
    faces = faces[ok[faces].all(axis=1)]
    values, mask = source.sample(verts, order=int(order), fill_value=fill_value)
    warnings = []
    if surface.n_holes:
        warnings.append(f"{surface.n_holes} column(s) without the sheet are holes (not shown)")
    return SurfaceResult(
        surface=surface,
        vertices=verts,
        faces=faces,
        uv=uv,
        shape=(nu, nv),
        values=values,
        mask=mask,
        warnings=warnings,
        inputs=inputs,
    )


def _add(viewer, link, make_surface, name, asynchronous=False):
    """Build the height field (``make_surface()``), its mesh and texture, then add the
    layer: now, or in a thread worker with only the layer added on the UI thread."""
    from . import first_use
    from .volume import VolumeSource

    link.params["resolution"] = float(link.params.get("resolution", 1.0))
    resolution, order = link.params["resolution"], link.params.get("order", 1)
    fill, source = link.fill_value(), VolumeSource.from_layer(link.volume_layer)
    stages = state_of(viewer).volume_source(link.volume_layer).warm_stages("sheet")

    def job():
        surface = make_surface()
        return _build_result(surface, link.volume_layer, resolution, order, fill, source)

    if not asynchronous:
        first_use.ensure(stages)
        return _place(viewer, link, job(), name)
    link._build_in_worker(job, stages, lambda result: _place(viewer, link, result, name), name)
    return link


def _place(viewer, link, result, name):
    """Add a built sheet's Surface layer (UI thread)."""
    from .feedback import notify
    from .surfaces import surface_layer_data, surface_layer_kwargs

    data, colours = surface_layer_data(result, link.volume_layer)
    kwargs = surface_layer_kwargs(link.volume_layer, name, _meta_stub(link, result))
    kwargs["metadata"] = {SHEET_KEY: link.metadata_dict()}
    layer = viewer.add_surface(data, vertex_colors=colours, **kwargs)
    link.layer = layer
    link.result = result
    state_of(viewer).links[layer.unique_id] = link  # found by get_link, like any surface
    if result.warnings:
        notify("info", f"{layer.name}: " + "; ".join(result.warnings))
    link.events.rebuilt(value=result)
    return link


def _meta_stub(link, result):
    class _Stub:
        def to_metadata(self):
            return {}

    return _Stub()


def _check_params(resolution, order):
    if not (np.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be a finite number > 0, got {resolution!r}")
    if order not in (0, 1):
        raise ValueError(f"order must be 0 (nearest) or 1 (linear), got {order!r}")


def label_value(layer, label) -> int:
    """The label value of ``label``: an int, or a name from the layer's ``features``."""
    if isinstance(label, (int, np.integer)) and not isinstance(label, bool):
        return int(label)
    if isinstance(label, str):
        if label.strip().lstrip("-").isdigit():
            return int(label)
        feats = getattr(layer, "features", None)
        if feats is not None and len(feats):
            for col in ("name", "label_name", "names"):
                if col in feats:
                    hit = feats.index[feats[col].astype(str) == label]
                    if len(hit):
                        values = feats["index"] if "index" in feats else feats.index
                        return int(values[hit[0]])
        raise ValueError(
            f"no label named {label!r} in layer {layer.name!r}; give its value or a name from "
            "the layer's features"
        )
    raise ValueError(f"label must be a label value or name, got {label!r}")


def add_surface_from_labels(
    viewer,
    labels_layer,
    label,
    volume_layer=None,
    *,
    axis: int = 0,
    side: str = "low",
    smoothing=None,
    resolution: float = 1.0,
    order: int = 1,
    name: str | None = None,
    asynchronous: bool = False,
) -> SheetLink:
    """A textured surface from one label's boundary seen along ``axis`` (methods §10.1).

    Parameters
    ----------
    viewer : napari.Viewer
    labels_layer : napari.layers.Labels or str
    label : int or str
        The label value, or its name in the layer's ``features``.
    volume_layer : napari.layers.Image or str, optional
        Volume to texture from; default the first 3D Image layer.
    axis, side, smoothing
        As :func:`napari_curved_sections.geometry.height_field_from_labels` (smoothing in
        world units).
    resolution : float
        Vertices per voxel of the texture mesh.
    order : {0, 1}
        Texture interpolation.
    asynchronous : bool
        Build the height field, mesh and texture in a thread worker and return the link
        at once (the widgets' form): ``.layer`` is set when the layer is added
        (``.wait()`` for scripts); an error is then one notification (``.error``).

    Returns
    -------
    SheetLink
        ``.layer`` the Surface layer, ``.result.surface`` the core surface.
    """
    from ..geometry import height_field_from_labels

    viewer = unwrap(viewer)
    lab = find_layer(viewer, labels_layer)
    if type(lab).__name__ != "Labels":
        raise ValueError(f"layer {lab.name!r} is a {type(lab).__name__} layer, not Labels")
    vol = _volume(viewer, volume_layer)
    _check_params(resolution, order)
    value = label_value(lab, label)
    data = lab.data[0] if lab.multiscale else lab.data
    transform = _transform(lab)

    def make_surface():
        return height_field_from_labels(
            data, value, axis=axis, side=side, smoothing=smoothing, **transform
        )

    params = {
        "label": value,
        "axis": int(axis),
        "side": side,
        "smoothing": smoothing,
        "resolution": float(resolution),
        "order": int(order),
    }
    link = SheetLink(viewer, "labels", lab, vol, params)
    return _add(viewer, link, make_surface, name or f"{lab.name} {value} surface", asynchronous)


def add_surface_from_image(
    viewer,
    image_layer,
    volume_layer=None,
    *,
    axis: int = 0,
    method: str = "max",
    smoothing=None,
    resolution: float = 1.0,
    order: int = 1,
    name: str | None = None,
    asynchronous: bool = False,
) -> SheetLink:
    """A textured surface through the brightest sheet of an image (methods §10.1).

    Parameters as :func:`add_surface_from_labels`; ``method`` as
    :func:`napari_curved_sections.geometry.height_field_from_image`. The texture volume
    defaults to the image itself.
    """
    from ..geometry import height_field_from_image

    viewer = unwrap(viewer)
    img = find_layer(viewer, image_layer)
    if type(img).__name__ != "Image":
        raise ValueError(f"layer {img.name!r} is a {type(img).__name__} layer, not an Image")
    vol = img if volume_layer is None else _volume(viewer, volume_layer)
    _check_params(resolution, order)
    data = img.data[0] if img.multiscale else img.data
    transform = _transform(img)

    def make_surface():
        return height_field_from_image(
            data, axis=axis, method=method, smoothing=smoothing, **transform
        )

    params = {
        "axis": int(axis),
        "method": method,
        "smoothing": smoothing,
        "resolution": float(resolution),
        "order": int(order),
    }
    link = SheetLink(viewer, "image", img, vol, params)
    return _add(viewer, link, make_surface, name or f"{img.name} sheet", asynchronous)


def _mesh_result(mesh, volume_layer, order: int, fill_value: float):
    """The SurfaceResult of a mesh: its own (welded) vertices and faces, textured."""
    from .surfaces import SurfaceInputs, SurfaceResult
    from .volume import VolumeSource

    source = VolumeSource.from_layer(volume_layer)
    inputs = SurfaceInputs(kind="mesh", curves=(), volume=source, order=int(order))
    verts = np.asarray(mesh.vertices, dtype=np.float32)
    values, mask = source.sample(verts, order=int(order), fill_value=fill_value)
    warnings = []
    if not mask.all():
        warnings.append(f"{int((~mask).sum())} vertex/vertices outside the volume")
    return SurfaceResult(
        surface=mesh,
        vertices=verts,
        faces=np.asarray(mesh.faces),
        uv=np.asarray(mesh.uv),
        shape=(len(verts), 1),
        values=values,
        mask=mask,
        warnings=warnings,
        inputs=inputs,
    )


def mesh_from_layer(layer):
    """The :class:`~napari_curved_sections.geometry.MeshSurface` of a napari Surface layer,
    its vertices mapped to world ``(z, y, x)`` by the layer's transform.

    Raises
    ------
    ValueError
        Not a Surface layer, not 3D, no faces, or not a disk (the core's message).
    """
    if type(layer).__name__ != "Surface":
        raise ValueError(f"layer {layer.name!r} is a {type(layer).__name__} layer, not a Surface")
    verts = np.asarray(layer.data[0], dtype=float)
    faces = np.asarray(layer.data[1])
    if verts.ndim != 2 or verts.shape[1] < 3:
        raise ValueError(f"mesh layer {layer.name!r} must hold 3D vertices, got {verts.shape}")
    if faces.ndim != 2 or len(faces) == 0:
        raise ValueError(f"mesh layer {layer.name!r} has no faces; a surface needs triangles")
    world = np.asarray(layer._data_to_world(verts), dtype=float)[:, -3:]
    from ..geometry import MeshSurface

    try:
        return MeshSurface(world, faces)
    except ValueError as exc:
        raise ValueError(f"mesh layer {layer.name!r}: {exc}") from None


def add_surface_from_mesh(
    viewer, mesh_layer, volume_layer=None, *, order: int = 1, name: str | None = None
) -> SheetLink:
    """A textured surface from a napari Surface layer's triangles (methods §10.2).

    The mesh must be a topological disk (one connected, manifold, orientable patch with
    one boundary loop); it flattens by parallel or radial planes. The source layer is
    hidden (the textured copy lies on it) and kept.

    Parameters
    ----------
    viewer : napari.Viewer
    mesh_layer : napari.layers.Surface or str
        Vertices in the layer's data coordinates (its scale/translate/affine map them to
        world, as napari draws them).
    volume_layer : napari.layers.Image or str, optional
        Volume to texture from; default the first Image layer.
    order : {0, 1}
        Texture interpolation.
    name : str, optional
        Default ``"<mesh layer> textured"``.

    Returns
    -------
    SheetLink
        ``.layer`` the textured Surface layer, ``.result.surface`` the MeshSurface.

    Raises
    ------
    ValueError
        Not a Surface layer, no faces, not a disk (named), no volume — nothing is added.
    """
    from .feedback import notify
    from .surfaces import surface_layer_data, surface_layer_kwargs

    viewer = unwrap(viewer)
    src = find_layer(viewer, mesh_layer)
    vol = _volume(viewer, volume_layer)
    _check_params(1.0, order)
    mesh = mesh_from_layer(src)
    link = SheetLink(viewer, "mesh", src, vol, {"order": int(order)})
    result = _mesh_result(mesh, vol, order, link.fill_value())
    if _unit_of(src) not in (None, _unit_of(vol)):
        result.warnings.append(
            f"its units ({_unit_of(src)}) differ from the volume's ({_unit_of(vol)}); lengths "
            "are in the volume's"
        )
    data, colours = surface_layer_data(result, vol)
    kwargs = surface_layer_kwargs(vol, name or f"{src.name} textured", None)
    kwargs["metadata"] = {SHEET_KEY: link.metadata_dict()}
    layer = viewer.add_surface(data, vertex_colors=colours, **kwargs)
    src.visible = False  # the textured copy lies on it
    link.layer, link.result = layer, result
    state_of(viewer).links[layer.unique_id] = link
    notes = [f"{mesh.n_faces} faces from {src.name!r} (hidden)"] + result.warnings
    notify("info", f"{layer.name}: " + "; ".join(notes))
    link.events.rebuilt(value=result)
    return link


def _unit_of(layer):
    try:
        return str(layer.units[-1])
    except (AttributeError, IndexError, TypeError):
        return None


def rebuild_sheet(viewer, layer) -> SheetLink:
    """Build a height-field surface again from the source and parameters in ``layer``'s
    metadata (a saved session's record)."""
    viewer = unwrap(viewer)
    layer = find_layer(viewer, layer)
    rec = layer.metadata.get(SHEET_KEY)
    if not isinstance(rec, dict) or rec.get("kind") not in ("labels", "image", "mesh"):
        raise ValueError(f"layer {layer.name!r} holds no height-field or mesh surface record")
    common = {
        "smoothing": rec.get("smoothing"),
        "resolution": float(rec.get("resolution", 1.0)),
        "order": int(rec.get("order", 1)),
    }
    name = layer.name
    viewer.layers.remove(layer)
    if rec["kind"] == "mesh":
        return add_surface_from_mesh(
            viewer, rec["source_layer"], rec["volume_layer"], order=common["order"], name=name
        )
    if rec["kind"] == "labels":
        return add_surface_from_labels(
            viewer,
            rec["source_layer"],
            int(rec["label"]),
            rec["volume_layer"],
            axis=int(rec["axis"]),
            side=rec["side"],
            name=name,
            **common,
        )
    return add_surface_from_image(
        viewer,
        rec["source_layer"],
        rec["volume_layer"],
        axis=int(rec["axis"]),
        method=rec["method"],
        name=name,
        **common,
    )


def _volume(viewer, volume_layer):
    if volume_layer is not None:
        return find_layer(viewer, volume_layer)
    for ly in viewer.layers:
        if type(ly).__name__ == "Image":
            return ly
    raise ValueError("no Image layer to texture the surface from; open a volume first")


# ---- sessions -----------------------------------------------------------------------------
def sheet_entry(viewer, name: str, record: dict, data=None) -> dict:
    """The session document's ``sheets`` entry of a sheet or mesh Surface layer.

    Parameters
    ----------
    viewer : napari.Viewer or None
        Where the live link (exact mesh) and the source layer (its file record) are found.
    name : str
        The Surface layer's name.
    record : dict
        Its :data:`SHEET_KEY` metadata.
    data : tuple, optional
        The layer's data ``(vertices, faces, values)`` (a mesh without a live link).

    Returns
    -------
    dict
        :class:`~napari_curved_sections.io.document.SheetSpec` fields (``volume`` is the
        texture volume's layer name).
    """
    kind = record.get("kind")
    spec = {"name": name, "type": kind, "source": record.get("source_layer")}
    spec["volume"] = record.get("volume_layer")
    for key in ("label", "axis", "side", "method", "smoothing", "resolution", "order"):
        if record.get(key) is not None:
            spec[key] = record[key]
    if kind == "labels":
        spec.pop("method", None)
    if kind != "labels":
        spec.pop("side", None)
    link = _live_sheet(viewer, name, record)
    if kind == "mesh":
        for key in ("label", "axis", "side", "method", "smoothing", "resolution"):
            spec.pop(key, None)
        if link is not None:
            mesh = link.result.surface
            verts, faces = np.asarray(mesh.vertices, float), np.asarray(mesh.faces)
        elif data is not None:
            verts, faces = np.asarray(data[0], float), np.asarray(data[1])
        else:
            verts = faces = None
        if verts is not None:
            spec["vertices"] = verts.tolist()
            spec["faces"] = faces.astype(int).tolist()
    elif viewer is not None and spec["source"] in viewer.layers:
        rec = _source_record(viewer.layers[spec["source"]])
        if rec is not None:
            spec["source_volume"] = rec.model_dump(exclude_none=True)
    return spec


def _live_sheet(viewer, name, record):
    if viewer is None or name not in viewer.layers:
        return None
    layer = viewer.layers[name]
    link = state_of(viewer).links.get(layer.unique_id)
    if not isinstance(link, SheetLink) or layer.metadata.get(SHEET_KEY) != record:
        return None
    return link


def _layer_affine(layer) -> np.ndarray:
    """The data → world ``(z, y, x)`` 4 x 4 matrix of a 3D layer."""
    m = np.asarray(layer._data_to_world.affine_matrix, dtype=float)
    return m[-4:, -4:]


def _source_record(layer):
    """The file (or sample) record of a labels or image layer, or None."""
    from ..io.provenance import volume_spec

    if type(layer).__name__ == "Image":
        from .readers import volume_record

        try:
            return volume_record(layer)
        except (ValueError, AttributeError):
            return None
    src = getattr(layer.source, "path", None)
    if not src:
        return None
    data = layer.data[0] if layer.multiscale else layer.data
    unit = _unit_of(layer)
    unit = None if unit in ("pixel", "px", "") else unit
    try:
        return volume_spec(src, _layer_affine(layer), data.shape, data.dtype, unit)
    except ValueError:
        return None


def add_sheet(viewer, spec, volume_layer, notes: list, document=None):
    """Rebuild a session's sheet or mesh surface; None (and a note) when it cannot be.

    Parameters
    ----------
    viewer : napari.Viewer
    spec : SheetSpec
    volume_layer : napari.layers.Image
        The texture volume.
    notes : list of str
        Receives what was skipped, opened or differs.
    document : str, optional
        The document's path (a relative source file is resolved against it).
    """
    try:
        if spec.type == "mesh":
            source = _session_mesh(viewer, spec, volume_layer, notes)
            return add_surface_from_mesh(
                viewer, source, volume_layer, order=spec.order, name=spec.name
            )
        source = _session_source(viewer, spec, notes, document)
        if source is None:
            return None
        common = {
            "axis": spec.axis,
            "smoothing": spec.smoothing,
            "resolution": spec.resolution or 1.0,
            "order": spec.order,
            "name": spec.name,
        }
        if spec.type == "labels":
            return add_surface_from_labels(
                viewer, source, spec.label, volume_layer, side=spec.side, **common
            )
        return add_surface_from_image(viewer, source, volume_layer, method=spec.method, **common)
    except ValueError as exc:
        notes.append(f"surface {spec.name!r} not built: {exc}")
        return None


def _session_source(viewer, spec, notes, document):
    """The labels or image layer of a sheet: open by name (checked against its record),
    else opened from the record."""
    from ..io.provenance import geometry_differences, resolve_source

    want = "Labels" if spec.type == "labels" else "Image"
    rec = spec.source_volume
    if spec.source in viewer.layers and type(viewer.layers[spec.source]).__name__ == want:
        layer = viewer.layers[spec.source]
        if rec is not None:
            data = layer.data[0] if layer.multiscale else layer.data
            diff = geometry_differences(
                rec, affine=_layer_affine(layer), shape=data.shape, dtype=data.dtype
            )
            if diff:
                what = "; ".join(diff)
                notes.append(f"layer {layer.name!r} differs from the session's: {what}")
        return layer
    if rec is not None:
        if want == "Image":
            from .readers import open_recorded_volume

            layer = open_recorded_volume(viewer, rec, document, notes)
            if layer is not None:
                layer.name = spec.source
            return layer
        try:
            layers = viewer.open(resolve_source(rec, document), layer_type="labels")
        except Exception as exc:  # napari's readers raise many kinds
            notes.append(f"surface {spec.name!r}: labels {rec.source!r} not opened: {exc}")
            return None
        layers[0].name = spec.source
        return layers[0]
    notes.append(
        f"surface {spec.name!r} not built: its {want.lower()} layer {spec.source!r} is not "
        "open; open it, then the session again"
    )
    return None


def _session_mesh(viewer, spec, volume_layer, notes):
    """The Surface layer of a mesh surface: open by name with the session's mesh, else the
    session's mesh added (hidden) as that layer."""
    name = spec.source
    if spec.vertices is None:
        if name in viewer.layers and type(viewer.layers[name]).__name__ == "Surface":
            return viewer.layers[name]
        raise ValueError(f"its mesh layer {name!r} is not open; open it, then the session again")
    verts = np.asarray(spec.vertices, dtype=np.float64)
    faces = np.asarray(spec.faces, dtype=np.int64)
    if name in viewer.layers and type(viewer.layers[name]).__name__ == "Surface":
        try:
            mesh = mesh_from_layer(viewer.layers[name])
            if mesh.vertices.shape == verts.shape and np.array_equal(mesh.vertices, verts):
                return viewer.layers[name]
        except ValueError:
            pass
        notes.append(f"mesh layer {name!r} differs from the session's; the session's is used")
    units = volume_layer.units[-3:]  # the session's mesh is in the volume's world
    return viewer.add_surface((verts, faces), name=name, visible=False, units=units)
