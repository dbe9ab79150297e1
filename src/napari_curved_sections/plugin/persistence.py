"""napari reader and writer of ``*.curved.json`` sessions, and their console helpers.

A session is the :class:`~napari_curved_sections.io.Document` of the viewer's marker
curves (world ``(z, y, x)`` control points), the volumes used (layer name, file or sample,
geometry, shape, dtype, units), the ruled and Coons surfaces built on them (kind, curve
names, width, θ, display resolution, texture order, *its own volume*), the surfaces found
in a labels, image or mesh layer (``sheets``: source layer and its file record, label,
axis, side, smoothing, method, texture volume; a mesh's triangles), each surface's flat
view (method, focus, φ / plane normal, Δθ, steps, pixel size, interpolation, slab, extra
channels, display orientation), the straightened CPRs (curve, volume, width, angle, slab,
thickness, pixel size) and the cross-section panels (curve, volume, position, size, pixel
size, labels). The document is validated on load; nothing in it is executed.

* Reader (``File ▸ Open``, ``viewer.open(path, plugin="napari-curved-sections")``):
  :func:`get_reader` returns ``None`` for anything but a ``*.curved.json`` file, else
  :func:`read_curved_json`, which adds the session to :func:`napari.current_viewer` through
  the console API — curves with :func:`~.viewer_api.add_marker_curve`, surfaces with
  :func:`~.viewer_api.add_ruled_surface` / :func:`~.viewer_api.add_coons_surface` (live,
  linked to the document's volume layer by name, else to the first 3D image layer) and flat
  views with :func:`~.viewer_api_flat.flatten_surface` — and reports napari's null-layer
  sentinel ``[(None,)]`` (it added the layers itself). A bad document is one error
  notification naming the bad field; nothing is added then.
* Writer (``File ▸ Save Selected Layers…`` with a ``.curved.json`` name,
  ``viewer.layers.save(path, selected=True, plugin="napari-curved-sections")``):
  :func:`write_curved_json` records the marker-curve Points layers (data mapped to world
  by each layer's scale / translate / rotate / shear / affine), the Surface layers'
  :class:`~.metadata.SurfaceMeta` and the flat views; other layers of the selection (the
  volume, curve displays, slice crossings) are ignored.
* Console: :func:`save_session` / :func:`open_session`.

Examples
--------
In napari's console (``viewer`` is in scope)::

    from napari_curved_sections.plugin.persistence import open_session, save_session

    save_session(viewer, "chest.curved.json")          # every curve, surface, flat view
    session = open_session(viewer, "chest.curved.json")
    session.surfaces["chest wall"].layer               # the rebuilt, live Surface layer
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from .._constants import METADATA_KEY, ROLE_FLAT_VIEW, ROLE_MARKER_CURVE, ROLE_SURFACE
from ..geometry import MarkerCurve
from ..io import Document, DocumentError, load_document, save_document
from ..io.document import VERSION
from ..io.provenance import with_document_path
from . import vessel
from . import viewer_api as api
from . import viewer_api_flat as flat_api
from ._util import find_layer, unwrap, window_shown
from .curves import world_points
from .metadata import FlatViewMeta, MarkerCurveMeta, SurfaceMeta
from .readers import check_recorded_volume, volume_record
from .sheets import SHEET_KEY, add_sheet, sheet_entry
from .state import state_of
from .surfaces import get_link
from .volume import VolumeSource

__all__ = [
    "SUFFIX",
    "Session",
    "add_document",
    "document_from_layer_data",
    "get_reader",
    "open_session",
    "read_curved_json",
    "reopening",
    "save_session",
    "wait_for_reopen",
    "write_curved_json",
]

#: file name ending of a session document
SUFFIX = ".curved.json"
_DEFAULT_COLOR = "yellow"


@dataclass
class Session:
    """What :func:`add_document` added to a viewer.

    Attributes
    ----------
    curves : dict of str to napari.layers.Points
        Document curve name → marker-curve layer (its name may carry a ``[1]`` suffix
        when the viewer already had a layer of that name).
    surfaces : dict of str to SurfaceLink
        Document surface name → live surface link (``.layer`` is the Surface layer).
    flat_views : dict of str to FlatViewController
        Document surface name → its flat view.
    volumes : dict of str to napari.layers.Image
        Document volume name → the layer used for it (volumes that could not be found are
        absent; a warning named each).
    volume_layer : napari.layers.Image or None
        The volume the first surface samples.
    cprs : list of CPRView
        The straightened CPRs, in document order (those that could be made).
    sections : list of CrossSectionView
        The cross-section panels, in document order.
    warnings : list of str
        Everything that was skipped or approximated (also shown as notifications).
    """

    curves: dict = field(default_factory=dict)
    surfaces: dict = field(default_factory=dict)
    flat_views: dict = field(default_factory=dict)
    volumes: dict = field(default_factory=dict)
    volume_layer: object = None
    cprs: list = field(default_factory=list)
    sections: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    pending: list = field(default_factory=list)

    @property
    def done(self) -> bool:
        """False while File ▸ Open still adds curves that nothing else uses (one per
        event-loop turn, after everything else is in)."""
        return not self.pending

    def wait(self, timeout: float = 120.0) -> bool:
        """Process Qt events until every curve is in (scripts, tests); True when done."""
        if not self.done:
            from ._qt.events import wait_until

            wait_until(lambda: self.done, timeout, nap=0.002)
        return self.done


# ---- reader ---------------------------------------------------------------------------
def get_reader(path):
    """npe2 reader hook: :func:`read_curved_json` for a ``*.curved.json`` file, else None.

    Parameters
    ----------
    path : str or list of str
        One path (a one-element list is accepted; several paths are not a session).

    Returns
    -------
    callable or None
    """
    if isinstance(path, (list, tuple)):
        if len(path) != 1:
            return None
        path = path[0]
    try:
        name = os.fspath(path)
    except TypeError:
        return None
    if not isinstance(name, str) or not name.lower().endswith(SUFFIX) or os.path.isdir(name):
        return None
    return read_curved_json


def read_curved_json(path):
    """Read a session into :func:`napari.current_viewer` (the reader function).

    Parameters
    ----------
    path : str or list of str

    Returns
    -------
    list
        ``[(None,)]``, napari's null-layer sentinel: the layers were added directly (live
        surfaces need the viewer). Without a current viewer, the curves as layer-data
        tuples ``(points, {"name", "face_color", "metadata"}, "points")``; surfaces and
        flat views are then left out (a warning says so).

    Notes
    -----
    A document that is unreadable, malformed, of another version or hostile shows one
    error notification (the :class:`DocumentError` message, which names the bad field)
    and adds nothing; the sentinel is still returned so napari does not raise a second,
    less precise error.
    """
    import napari

    from .feedback import notify

    if isinstance(path, (list, tuple)):
        path = path[0]
    try:
        doc = load_document(path)
    except DocumentError as exc:
        notify("error", f"Cannot open session: {exc}")
        return [(None,)]
    viewer = napari.current_viewer()
    if viewer is None:
        if doc.surfaces:
            notify(
                "warning",
                f"{os.path.basename(path)}: no open viewer; only the curves are read (open "
                "the file from a viewer to rebuild the surfaces and flat views)",
            )
        return _curve_layer_data(doc)
    try:
        add_document(viewer, doc, document_path=path, staged=True)
    except DocumentError as exc:
        notify("error", f"Cannot open session: {exc}")
    return [(None,)]


def open_session(viewer, path, *, volume_layer=None) -> Session:
    """Open a ``*.curved.json`` session in ``viewer`` (console helper).

    Parameters
    ----------
    viewer : napari.Viewer
    path : str or os.PathLike
    volume_layer : napari.layers.Image or str, optional
        The volume the surfaces sample (default: the document's volume layer by name, else
        the first 3D image layer).

    Returns
    -------
    Session

    Raises
    ------
    DocumentError
        The file is not a valid session, or its geometry cannot be built (nothing is
        added then).
    """
    return add_document(viewer, load_document(path), volume_layer=volume_layer, document_path=path)


def reopening(viewer) -> bool:
    """True while a session opened by File ▸ Open in ``viewer`` still adds curves (see
    :attr:`Session.done`)."""
    return any(not s.done for s in state_of(unwrap(viewer)).reopening)


def wait_for_reopen(viewer, timeout: float = 120.0) -> bool:
    """Process Qt events until the sessions File ▸ Open is adding to ``viewer`` are
    complete (scripts, tests after ``viewer.open("x.curved.json")``); True when done."""
    from ._qt.events import wait_until

    return wait_until(lambda: not reopening(viewer), timeout, nap=0.002)


def add_document(
    viewer, doc: Document, *, volume_layer=None, document_path=None, staged: bool = False
) -> Session:
    """Add a document's curves, surfaces and flat views to ``viewer``.

    The surfaces are checked (built in the core) before anything is added. Surfaces need
    a volume layer; without one, the curves are added and a warning says the surfaces
    were skipped. A surface or flat view that fails to build is skipped with a warning;
    the rest is added.

    Parameters
    ----------
    viewer : napari.Viewer
    doc : Document
    volume_layer : napari.layers.Image or str, optional
        See :func:`open_session`.
    document_path : str or os.PathLike, optional
        Where the document was read from: the recorded volume's relative path is resolved
        against its folder. A viewer without the recorded volume gets it opened from
        there (a warning says so, or that the file is gone); an open volume whose
        geometry differs from the recorded one gives a warning naming the difference.
    staged : bool
        Add the curves that no surface, CPR or section uses after the rest, one per
        event-loop turn, each moved to its document place (File ▸ Open: the window is
        frozen for the views only); :attr:`Session.done` turns True when they are in.

    Returns
    -------
    Session

    Raises
    ------
    DocumentError
        A surface cannot be built from the document (names ``surfaces[i]``).
    """
    from .feedback import notify

    viewer = unwrap(viewer)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the live build reports these again, once
        doc.build_surfaces()
    session = Session()
    staged = staged and window_shown(viewer)  # a hidden viewer has no event loop to wait for
    used = {n for spec in doc.surfaces for n in spec.curves}
    used |= {spec.curve for spec in (*doc.cprs, *doc.sections)}
    for c in doc.curves:
        if staged and c.name not in used:
            session.pending.append(c)
        else:
            _add_curve(viewer, c, session)
    volumes = _Volumes(viewer, doc, volume_layer, document_path, session)
    for spec in doc.surfaces:
        vol = volumes.get(spec.volume, f"surface {spec.name!r}")
        if vol is None:
            continue
        if session.volume_layer is None:
            session.volume_layer = vol
        link = _add_surface(viewer, spec, session, vol)
        if link is not None and spec.flatten is not None:
            channels = [volumes.channel(n, spec.name) for n in spec.channels]
            _add_flat_view(viewer, spec, link, session, [c for c in channels if c is not None])
    for i, spec in enumerate(doc.cprs):
        vol = volumes.get(spec.volume, f"CPR {i} ({spec.curve!r})")
        session.cprs.append(None if vol is None else _add_cpr(viewer, spec, vol, session))
    for spec in doc.sections:
        vol = volumes.get(spec.volume, f"cross-section of {spec.curve!r}")
        if vol is not None:
            _add_section(viewer, spec, vol, session)
    for spec in doc.sheets:  # surfaces found in a labels, image or mesh layer
        vol = volumes.get(spec.volume, f"surface {spec.name!r}")
        notes = session.warnings
        link = None if vol is None else add_sheet(viewer, spec, vol, notes, document_path)
        if link is not None:
            session.surfaces[spec.name] = link
            if spec.flatten is not None:
                _add_flat_view(viewer, spec, link, session, [])
    session.cprs = [c for c in session.cprs if c is not None]
    session.volumes = volumes.found
    volumes.report()
    for message in session.warnings:
        notify("warning", message)
    if session.pending:
        state_of(viewer).reopening.append(session)
        _add_pending_curves(viewer, doc, session)
    return session


def _add_curve(viewer, c, session):
    layer = api.add_marker_curve(
        viewer,
        np.asarray(c.points, dtype=np.float64),
        name=c.name,
        color=c.color or _DEFAULT_COLOR,
    )
    layer.mode = "pan_zoom"
    session.curves[c.name] = layer
    return layer


def _add_pending_curves(viewer, doc, session) -> None:
    """One pending curve per event-loop turn, each moved before the next document curve
    already in (the layer list keeps the document's order)."""
    from ._qt.events import call_soon
    from .feedback import notify

    order = [c.name for c in doc.curves]

    def turn():
        if not window_shown(viewer):  # closed meanwhile: nothing more to add
            session.pending.clear()
        if not session.pending:
            return
        c = session.pending[0]
        try:
            layer = _add_curve(viewer, c, session)
            after = order[order.index(c.name) + 1 :]
            nxt = next((session.curves[n] for n in after if n in session.curves), None)
            if nxt is not None and nxt in viewer.layers:
                viewer.layers.move(viewer.layers.index(layer), viewer.layers.index(nxt))
        except Exception as exc:  # one curve that cannot be added must not stop the rest
            notify("warning", f"curve {c.name!r} of the session not added: {exc}")
        session.pending.pop(0)
        if session.pending:
            call_soon(turn)
        else:
            staged = state_of(viewer).reopening
            if session in staged:
                staged.remove(session)

    call_soon(turn)


class _Volumes:
    """The layer of each volume of a document, found (or opened) once, on first use.

    A volume is the viewer's layer of its name; a recorded one missing from the viewer is
    opened from its file or sample (:func:`~.readers.check_recorded_volume`, which also
    warns when the open one differs). A document with one volume (every version-1
    document) falls back to the first 3D image layer, as before; with several, a missing
    volume's surfaces and views are skipped and one warning per volume names them.
    """

    def __init__(self, viewer, doc, explicit, document_path, session):
        self.viewer, self.doc, self.path, self.session = viewer, doc, document_path, session
        self.explicit = None if explicit is None else find_layer(viewer, explicit)
        self.found: dict = {}
        self.missing: dict = {}  # volume name -> what needed it
        self._looked: set = set()

    def get(self, name, user: str):
        """The layer for volume ``name`` (None: missing, ``user`` noted)."""
        key = name if name is not None else ""
        if key not in self._looked:
            self._looked.add(key)
            layer = self._find(name)
            if layer is not None:
                self.found[key] = layer
        layer = self.found.get(key)
        if layer is None:
            self.missing.setdefault(key, []).append(user)
        return layer

    def channel(self, name, surface):
        """A flat view's extra channel: the viewer's layer of that name (never opened: the
        channels of a file come with its first channel's layer)."""
        layer = self.found.get(name)
        if layer is None and name in self.viewer.layers:
            layer = self.viewer.layers[name]
        if layer is None:
            self.session.warnings.append(
                f"{surface}: channel {name!r} is not open; the flat view shows the others"
            )
        return layer

    def _find(self, name):
        if self.explicit is not None:
            layer = self.explicit
        else:
            layer = _pick_volume(self.viewer, name, fallback=len(self.doc.volumes) <= 1,
                                 notes=self.session.warnings)  # fmt: skip
        entry = self.doc.volume_entry(name)
        if entry is not None and entry.recorded is not None:
            record = SimpleNamespace(volume=entry.name, source_volume=entry.recorded)
            layer = check_recorded_volume(
                self.viewer,
                record,
                layer,
                self.path,
                self.session.warnings,
                explicit=self.explicit is not None,
            )
        return layer

    def report(self) -> None:
        for key, users in self.missing.items():
            what = f"volume {key!r}" if key else "the volume"
            self.session.warnings.append(
                f"{', '.join(users)} not made: {what} of the session is not open and could "
                "not be opened (surfaces and views need a 3D image layer; open the volume, "
                "then the session again)"
            )


def _pick_volume(viewer, name, *, fallback, notes):
    volumes = api.volume_layers(viewer)
    if name is not None:
        for ly in volumes:
            if ly.name == name:
                return ly
        if volumes and fallback:
            notes.append(
                f"volume layer {name!r} of the session is not open; the surfaces use "
                f"{volumes[0].name!r}"
            )
    return volumes[0] if volumes and (fallback or name is None) else None


def _add_surface(viewer, spec, session, volume):
    curves = [session.curves[n] for n in spec.curves]
    common = {
        "resolution": spec.resolution if spec.resolution is not None else 1.0,
        "order": spec.order,
        "name": spec.name,
    }
    try:
        if spec.type == "ruled":
            link = api.add_ruled_surface(
                viewer,
                curves[0],
                volume,
                width=spec.width,
                theta=spec.theta,
                **common,
            )
        else:
            link = api.add_coons_surface(viewer, curves, volume, **common)
    except ValueError as exc:
        session.warnings.append(f"surface {spec.name!r} not built: {exc}")
        return None
    session.surfaces[spec.name] = link
    return link


def _add_flat_view(viewer, spec, link, session, channels):
    try:
        ctl = flat_api.flatten_surface(viewer, link.layer, spec.flatten, channels=channels)
        if spec.display is not None:
            ctl.set_display(rotate=spec.display.rotate, flip=spec.display.flip)
    except ValueError as exc:
        session.warnings.append(f"{spec.name}: flat view not made: {exc}")
        return None
    session.flat_views[spec.name] = ctl
    return ctl


def _add_cpr(viewer, spec, volume, session):
    try:
        return vessel.add_straightened_cpr(
            viewer,
            session.curves[spec.curve],
            volume,
            width=spec.width,
            pixel_size=spec.pixel_size,
            angle=spec.angle,
            thickness=spec.thickness,
            slab=spec.slab,
            up=spec.up,
            order=spec.order,
        )
    except (TypeError, ValueError) as exc:
        session.warnings.append(f"CPR of {spec.curve!r} not made: {exc}")
        return None


def _add_section(viewer, spec, volume, session):
    labels = None
    if spec.labels is not None:
        if spec.labels in viewer.layers:
            labels = viewer.layers[spec.labels]
        else:
            session.warnings.append(
                f"cross-section of {spec.curve!r}: labels layer {spec.labels!r} is not open; "
                "the section is shown without the lumen"
            )
    cprs = session.cprs
    cpr = cprs[spec.cpr] if spec.cpr is not None and spec.cpr < len(cprs) else None
    try:
        view = vessel.add_cross_sections(
            viewer,
            session.curves[spec.curve],
            volume,
            size=spec.size,
            pixel_size=spec.pixel_size,
            up=spec.up,
            angle=spec.angle,
            labels_layer=labels,
            label=spec.label,
            cpr=cpr,
            step=spec.step,
        )
        view.set_position(spec.s)
    except (TypeError, ValueError) as exc:
        session.warnings.append(f"cross-section of {spec.curve!r} not made: {exc}")
        return None
    session.sections.append(view)
    return view


def _curve_layer_data(doc: Document) -> list:
    return [
        (
            np.asarray(c.points, dtype=np.float64),
            {
                "name": c.name,
                "face_color": c.color or _DEFAULT_COLOR,
                "metadata": {METADATA_KEY: MarkerCurveMeta(curve=c.name).to_metadata()},
            },
            "points",
        )
        for c in doc.curves
    ] or [(None,)]


# ---- writer ---------------------------------------------------------------------------
def write_curved_json(path: str, layer_data: list) -> list[str]:
    """npe2 writer: save the selected curves, surfaces and flat views as a session.

    Parameters
    ----------
    path : str
        Destination, ending in ``.curved.json``.
    layer_data : list of (data, attributes, layer_type)
        The selected layers (napari's full layer-data tuples).

    Returns
    -------
    list of str
        ``[path]``; ``[]`` (nothing written) when the selection holds nothing to save or a
        value the document cannot hold — an error notification names it then. (napari
        turns a ``ValueError`` raised by a writer into a vague "not a valid writer"
        warning, so the precise message is shown here instead.)
    """

    from .feedback import notify

    try:
        doc = document_from_layer_data(layer_data, viewer=_viewer_of(layer_data))
    except DocumentError as exc:
        notify("error", f"Cannot save session: {exc}")
        return []
    save_document(with_document_path(doc, path), path)
    return [os.fspath(path)]


def _viewer_of(layer_data):
    """The viewer whose layers ``layer_data`` are.

    napari gives a writer the layer-data tuples only. The current viewer is the window
    activated last, which a script saving another viewer's layers (``v1.layers.save``
    with ``v2`` open) does not change: its namesake flat views were saved instead.
    """
    import napari
    from napari.viewer import Viewer

    current = napari.current_viewer()
    others = [v for v in list(getattr(Viewer, "_instances", ())) if v is not current]
    for viewer in [current, *others]:
        if viewer is not None and all(_holds(viewer, item) for item in layer_data):
            return viewer
    return current


def _holds(viewer, item) -> bool:
    """Whether ``item`` (a layer-data tuple) is one of ``viewer``'s layers: the same name
    and the very same data objects."""
    data, attrs = item[0], (item[1] if len(item) > 1 else {}) or {}
    name = attrs.get("name")
    try:
        live = viewer.layers[name].data
    except (KeyError, TypeError, ValueError):
        return False
    if isinstance(data, (tuple, list)) and isinstance(live, (tuple, list)):
        # a Surface's (vertices, faces, values), a Shapes layer's list: made at each call
        return len(data) == len(live) and all(a is b for a, b in zip(data, live, strict=True))
    return live is data


def save_session(viewer, path, layers=None) -> str:
    """Save ``viewer``'s curves, surfaces and flat views as a ``*.curved.json`` file.

    Parameters
    ----------
    viewer : napari.Viewer
    path : str or os.PathLike
        ``.curved.json`` is appended when missing.
    layers : iterable of napari.layers.Layer, optional
        What to save (default: every layer; non-session layers are ignored).

    Returns
    -------
    str
        The path written.

    Raises
    ------
    DocumentError
        Nothing to save, or a value the document cannot hold.
    """
    viewer = unwrap(viewer)
    path = os.fspath(path)
    if not path.lower().endswith(SUFFIX):
        path += SUFFIX
    layers = viewer.layers if layers is None else [unwrap(ly) for ly in layers]
    doc = document_from_layer_data([ly.as_layer_data_tuple() for ly in layers], viewer=viewer)
    save_document(with_document_path(doc, path), path)
    return path


def document_from_layer_data(layer_data, *, viewer=None) -> Document:
    """The session document of a list of napari layer-data tuples.

    Parameters
    ----------
    layer_data : list of (data, attributes, layer_type)
        Marker-curve Points layers (by their metadata role), plugin Surface layers and
        flat-view layers are recorded; every other layer is ignored.
    viewer : napari.Viewer, optional
        Where the live surface links and flat views are looked up (the exact display
        resolution, flattening steps, and flat views of surfaces whose flat layers are not
        in ``layer_data`` — they live in the flat canvas).

    Returns
    -------
    Document
        Curves are named by layer name; a surface's curve that is not in ``layer_data``
        is recorded from the surface's control-point snapshot.

    Raises
    ------
    DocumentError
        No curve or surface in ``layer_data``, or an invalid value.
    """
    curves: dict = {}
    colors: dict = {}
    surfaces: list = []
    flats: dict = {}
    sheets: list = []
    units = None
    for data, attrs, ltype in layer_data:
        entry = (attrs.get("metadata") or {}).get(METADATA_KEY)
        role = entry.get("role") if isinstance(entry, dict) else None
        sheet = (attrs.get("metadata") or {}).get(SHEET_KEY)
        if ltype == "surface" and isinstance(sheet, dict):
            sheets.append((attrs["name"], sheet, data))
            units = units or _unit(attrs)
            continue
        if ltype == "points" and role == ROLE_MARKER_CURVE:
            pts = _curve_points(_world_points(data, attrs))
            if pts is None:
                continue  # an empty or one-point curve is not a definition yet
            curves[attrs["name"]] = pts
            color = _color(attrs.get("face_color"))
            if color is not None:
                colors[attrs["name"]] = color
            units = units or _unit(attrs)
        elif ltype == "surface" and role == ROLE_SURFACE:
            try:
                meta = SurfaceMeta.model_validate(entry)
            except ValueError as exc:
                raise DocumentError(f"layer {attrs.get('name')!r}: {exc}") from None
            surfaces.append((attrs["name"], meta))
            units = units or _unit(attrs)
        elif role == ROLE_FLAT_VIEW:
            try:
                meta = FlatViewMeta.model_validate(entry)
            except ValueError:
                continue
            if meta.kind == "image" or meta.surface_layer not in flats:
                flats[meta.surface_layer] = meta
    if not curves and not surfaces and not sheets:
        raise DocumentError(
            "nothing to save: select marker-curve Points layers or surfaces made by "
            "napari-curved-sections"
        )
    surface_specs = []
    volumes: dict = {}  # volume name -> its layer (None: not in the viewer)

    def use_volume(layer, name=None):
        name = layer.name if layer is not None else name
        if name is not None and volumes.get(name) is None:
            volumes[name] = layer
        return name

    for name, meta in surfaces:
        link = _live_link(viewer, name, meta)
        # the live link knows the curve layers' current names (renamed since the build)
        names = [ly.name for ly in link.curve_layers] if link else list(meta.curve_layers)
        for k, cname in enumerate(names):
            if cname not in curves:
                curves[cname] = np.asarray(meta.control_points[k], dtype=np.float64)
        spec = {"name": name, "type": meta.kind, "curves": names}
        if meta.kind == "ruled":
            spec.update(width=float(meta.width), theta=float(meta.theta or 0.0))
        resolution = _resolution(viewer, meta, link)
        if resolution is not None:
            spec["resolution"] = resolution
        spec["order"] = int(meta.order)
        if link is not None:
            spec["volume"] = use_volume(link.volume_layer)
        else:
            spec["volume"] = use_volume(_layer_named(viewer, meta.volume_layer), meta.volume_layer)
        flat = flats.get(name) or _live_flat(viewer, name)
        if flat is not None:
            spec["flatten"] = _flatten_spec(flat)
            if flat.channels:
                spec["channels"] = [use_volume(_layer_named(viewer, c), c) for c in flat.channels]
            if flat.rotate or flat.flip:
                spec["display"] = {"rotate": flat.rotate, "flip": flat.flip}
        surface_specs.append(spec)
    sheet_specs = []
    for name, record, layer_data_ in sheets:
        spec = sheet_entry(viewer, name, record, layer_data_)
        spec["volume"] = use_volume(_layer_named(viewer, spec["volume"]), spec["volume"])
        flat = flats.get(name) or _live_flat(viewer, name)
        if flat is not None:
            spec["flatten"] = _flatten_spec(flat)
            if flat.rotate or flat.flip:
                spec["display"] = {"rotate": flat.rotate, "flip": flat.flip}
        sheet_specs.append(spec)
    cprs, sections = _view_specs(viewer, curves, use_volume)
    data = {
        "format": "napari-curved-sections",
        "version": VERSION,
        "units": units or "mm",
        "curves": [
            {"name": n, "points": p.tolist(), **({"color": colors[n]} if n in colors else {})}
            for n, p in curves.items()
        ],
        "volumes": [_volume_entry(n, ly) for n, ly in volumes.items()],
        "surfaces": surface_specs,
        "cprs": cprs,
        "sections": sections,
        "sheets": sheet_specs,
    }
    return Document.from_data(data, source="session")


def _layer_named(viewer, name):
    if viewer is None or name is None or name not in getattr(viewer, "layers", ()):
        return None
    return viewer.layers[name]


def _volume_entry(name, layer) -> dict:
    """A volume of the document: its name and, when its file or sample is known, record."""
    entry = {"name": name}
    record = volume_record(layer) if layer is not None else None
    if record is not None:
        entry["recorded"] = record.model_dump(exclude_none=True)
    return entry


def _view_specs(viewer, curves, use_volume) -> tuple[list, list]:
    """The document entries of ``viewer``'s live CPRs and cross-sections (their curves
    added to ``curves`` when missing)."""
    if viewer is None:
        return [], []
    state = state_of(viewer)

    def curve_name(layer):
        if layer.name not in curves:
            pts = _curve_points(world_points(layer))
            if pts is None:
                return None
            curves[layer.name] = pts
        return layer.name

    cprs, index = [], {}
    for cpr in state.cprs:
        if cpr.closed or (curve := curve_name(cpr.curve_layer)) is None:
            continue
        opts = cpr.options
        spec = {
            "curve": curve,
            "volume": use_volume(cpr.volume_layer),
            "width": float(cpr.width),
            "pixel_size": float(cpr.pixel_size),
            "angle": float(opts.get("angle", 0.0)),
            "slab": str(opts.get("slab", "mean")),
            "thickness": float(opts.get("thickness", 0.0)),
            "order": int(opts.get("order", 1)),
        }
        if opts.get("up") is not None:
            spec["up"] = [float(x) for x in np.asarray(opts["up"], float)]
        index[id(cpr)] = len(cprs)
        cprs.append(spec)
    sections = []
    for sec in state.sections:
        if sec.closed or (curve := curve_name(sec.curve_layer)) is None:
            continue
        spec = {
            "curve": curve,
            "volume": use_volume(sec.volume_layer),
            "s": float(sec.s),
            "size": float(sec.size),
            "pixel_size": float(sec.pixel_size),
            "angle": float(sec.angle),
            "label": int(sec.label),
            "step": float(sec.step_size),
        }
        if sec.up is not None:
            spec["up"] = [float(x) for x in np.asarray(sec.up, float)]
        if sec.labels_layer is not None:
            spec["labels"] = sec.labels_layer.name
        if sec.cpr is not None and id(sec.cpr) in index:
            spec["cpr"] = index[id(sec.cpr)]
        sections.append(spec)
    return cprs, sections


def _world_points(data, attrs) -> np.ndarray:
    """World ``(n, 3)`` of a Points layer's data, by napari's own transform chain."""
    from napari.layers import Points

    pts = np.asarray(data, dtype=np.float64)
    if pts.ndim != 2 or len(pts) == 0:
        return np.zeros((0, 3))
    keys = ("scale", "translate", "rotate", "shear", "affine", "units")
    layer = Points(pts, ndim=pts.shape[1], **{k: attrs[k] for k in keys if k in attrs})
    return np.asarray(layer._data_to_world(pts), dtype=np.float64)[:, -3:]


def _curve_points(world: np.ndarray):
    """Control points as the live surfaces use them (double clicks merged), or None."""
    if len(world) < 2:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return MarkerCurve(world, merge_duplicates=True).points
        except ValueError:
            return None


def _color(face_color):
    from napari.utils.colormaps.standardize_color import rgb_to_hex

    fc = np.asarray(face_color if face_color is not None else [], dtype=float)
    if fc.ndim != 2 or len(fc) == 0 or fc.shape[1] != 4:
        return None
    hexa = str(rgb_to_hex(fc[:1])[0])
    return hexa[:7] if hexa.lower().endswith("ff") else hexa


def _unit(attrs):
    units = attrs.get("units")
    try:
        unit = f"{units[-1]:~}"
    except (TypeError, IndexError, ValueError):
        return None
    return unit if 0 < len(unit) <= 32 and unit != "px" else None


def _live_link(viewer, name, meta):
    """The live link of the Surface layer ``name`` of ``viewer`` described by ``meta``."""
    if viewer is None or name not in getattr(viewer, "layers", ()):
        return None
    layer = viewer.layers[name]
    try:
        link = get_link(layer)
        same = SurfaceMeta.from_layer(layer) == meta  # not another viewer's namesake
    except ValueError:
        return None
    return link if same else None


def _resolution(viewer, meta, link):
    if link is not None:
        return float(link.params.get("resolution", 1.0))
    if viewer is not None and meta.volume_layer in viewer.layers:
        try:
            voxel = VolumeSource.from_layer(viewer.layers[meta.volume_layer]).voxel_size
            return float(voxel / meta.spacing)
        except (ValueError, AttributeError, IndexError):
            return None
    return None


def _live_flat(viewer, surface_name):
    if viewer is None:
        return None
    for ctl in reversed(state_of(viewer).flat_views):
        if ctl.surface_layer.name == surface_name and ctl.result is not None:
            return ctl.meta("image")
    return None


def _flatten_spec(meta) -> dict:
    """The document's ``flatten`` entry of a flat view: its spec, every field kept."""
    return meta.spec.model_dump(mode="json", exclude_none=True)
