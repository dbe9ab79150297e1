"""The ``*.curved.json`` document: a versioned, validated record of surface definitions.

A document holds marker curves (control points in world units, napari order ``(z, y, x)``),
the volumes they were used on (layer name and, when known, the file or sample, geometry,
shape, dtype and units: :class:`VolumeEntry`), the ruled and Coons surfaces built on them
(by curve name, each on its own volume by name), and for each surface an optional
flattening definition (method, focus, plane, steps, pixel size, interpolation, slab), the
extra channels its flat view shows and the flat view's display orientation. Straightened
CPRs (:class:`CPRSpec`) and cross-section panels (:class:`SectionSpec`) are recorded too.
It is plain JSON, read with :func:`load_document` / :meth:`Document.from_json` and
validated by pydantic v2 models; nothing in it is ever executed, imported or unpickled, so
a :class:`~napari_curved_sections.ParametricSurface` (which wraps Python code) has no
representation here.

Every way a file can be wrong — unreadable, too large, not UTF-8 or not JSON, ``NaN`` /
``Infinity`` tokens, duplicate keys, nesting too deep, numbers too large, wrong types or
shapes, unknown keys, a wrong ``format`` or ``version``, duplicate names, references to
unknown curves — raises :class:`DocumentError` (a ``ValueError``) whose message names the
offending field by its path, e.g. ``surfaces[0].width``.

Types are strict: a JSON integer is accepted where a float is expected (``"width": 40``),
but booleans are never numbers and strings are never parsed; every number is finite and
bounded (``|x| <= 1e9``), every list and string has a maximum length. Floats are written
with ``repr`` by :mod:`json`, so a save/load round trip is bit-exact.

Versions: 2 (written now) records a volume per surface; version-1 documents (one volume
for the whole session: top-level ``volume`` and ``source_volume``) are still read, migrated
on load (:func:`migrate`): their one volume becomes ``volumes[0]`` and every surface's.

Example
-------
.. code-block:: json

    {"format": "napari-curved-sections", "version": 2, "units": "mm",
     "curves": [{"name": "aorta", "points": [[10.0, 20.0, 30.0], [12.0, 25.0, 31.0]]}],
     "volumes": [{"name": "CT"}],
     "surfaces": [{"name": "cpr", "type": "ruled", "curves": ["aorta"], "width": 40.0,
                   "volume": "CT", "flatten": {"method": "ruled", "pixel_size": 0.5}}]}
"""

from __future__ import annotations

import json
import math
import os
import re
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, StringConstraints, ValidationError, model_validator

from .._schema import (
    Color,
    Coord,
    Degrees,
    Name,
    NonNegative,
    Order,
    Positive,
    Steps,
    StrictModel,
    Vec3,
)
from ..spec import FlattenSpec
from ._files import atomic_write_text, read_regular_file

FORMAT = "napari-curved-sections"
VERSION = 2
#: document versions read (older ones are migrated on load)
READS = (1, 2)
#: Largest document read, bytes.
MAX_BYTES = 50 * 1024 * 1024
#: Largest JSON nesting accepted by the parser (the schema itself needs 5 levels).
MAX_DEPTH = 32
MAX_CURVES = 1000
MAX_SURFACES = 1000
MAX_POINTS = 100_000
MAX_COONS_CURVES = 256
MAX_VOLUMES = 256
MAX_VIEWS = 1000
#: extra channels of a flat view (4 channels in all)
MAX_CHANNELS = 3
MAX_ERRORS_SHOWN = 3
#: a mesh surface's inline triangles (:class:`SheetSpec`)
MAX_MESH_VERTICES = 200_000
MAX_MESH_FACES = 400_000
#: Validation stops after this many bad control points (a flood of them would take minutes
#: and gigabytes to list in full).
MAX_ERRORS = 20
_SURFACE_KEYS = [
    "name",
    "type",
    "curves",
    "width",
    "theta",
    "steps",
    "resolution",
    "order",
    "volume",
    "channels",
    "flatten",
    "display",
]
_INNER_LIST = re.compile(r"\[\s+([^\[\]{}\"]*?)\s+\]")

__all__ = [
    "CPRSpec",
    "CoonsSpec",
    "CurveSpec",
    "DisplaySpec",
    "Document",
    "DocumentError",
    "FlattenSpec",
    "RuledSpec",
    "SectionSpec",
    "SheetSpec",
    "VolumeEntry",
    "VolumeSpec",
    "load_document",
    "migrate",
    "save_document",
]


class DocumentError(ValueError):
    """A ``*.curved.json`` document is unreadable, malformed, of another version or hostile.

    The only error :func:`load_document` and :meth:`Document.from_json` raise. ``str(err)``
    is one line naming the bad field (``surfaces[1].flatten.pixel_size: ...``).

    Attributes
    ----------
    errors : list of (str, str)
        Every problem found as ``(field path, message)``; the path is ``""`` for problems
        of the file as a whole.
    """

    def __init__(self, message: str, errors: list[tuple[str, str]] | None = None):
        super().__init__(message)
        self.errors = list(errors) if errors is not None else [("", message)]


# ---- field types (shared with FlattenSpec) ------------------------------------------
class _Model(StrictModel):
    """Base of the document models (strict, no unknown keys)."""


class CurveSpec(_Model):
    """A marker curve: ordered control points in world units.

    Attributes
    ----------
    name : str
        Unique among the document's curves (1–128 characters, no control characters).
    points : list of [z, y, x]
        ``(n, 3)`` control points, ``2 <= n <= 100000``, world units, no two consecutive
        points equal.
    color : str, optional
        ``"#rrggbb"`` or ``"#rrggbbaa"``.
    """

    name: Name
    points: Annotated[list[Vec3], Field(min_length=2, max_length=MAX_POINTS)]
    color: Color | None = None

    @model_validator(mode="after")
    def _no_zero_chord(self):
        pts = np.asarray(self.points, dtype=np.float64)
        same = np.flatnonzero((np.diff(pts, axis=0) == 0).all(axis=1))
        if same.size:
            i = int(same[0])
            raise ValueError(
                f"points[{i}] and points[{i + 1}] coincide (a zero-length chord); remove one"
            )
        return self


class DisplaySpec(_Model):
    """How a flat view is shown: turned by ``rotate`` degrees counter-clockwise on screen,
    then mirrored left-right when ``flip``. The image, picking and measurement stay in flat
    coordinates; only the canvas turns.

    Attributes
    ----------
    rotate : {0, 90, 180, 270}
    flip : bool
    """

    rotate: Literal[0, 90, 180, 270] = 0
    flip: bool = False


class _SurfaceSpec(_Model):
    name: Name
    steps: Steps | None = None
    resolution: Positive | None = None
    order: Order = 1
    volume: Name | None = None
    channels: Annotated[list[Name], Field(max_length=MAX_CHANNELS)] = []  # noqa: RUF012
    flatten: FlattenSpec | None = None
    display: DisplaySpec | None = None

    def _domain(self) -> tuple[tuple[float, float], tuple[float, float]]:
        raise NotImplementedError

    @model_validator(mode="after")
    def _focus_in_domain(self):
        if self.flatten is not None and self.flatten.focus is not None:
            (u0, u1), (v0, v1) = self._domain()
            u, v = self.flatten.focus
            if not (u0 <= u <= u1 and v0 <= v <= v1):
                raise ValueError(
                    f"flatten.focus {[u, v]} lies outside the surface's parameter domain "
                    f"u in [{u0:g}, {u1:g}], v in [{v0:g}, {v1:g}]"
                )
        return self


class RuledSpec(_SurfaceSpec):
    """A ruled surface ``σ(t, v) = α(t) + v·p`` along one curve (methods §2).

    Attributes
    ----------
    name : str
        Unique among the document's surfaces.
    type : "ruled"
    curves : [str]
        Exactly one curve name: the directrix.
    width : float
        Extent along the ruling, world units, > 0.
    theta : float
        Rotation of the ruling from the PCA default, degrees.
    steps : [du, dv], optional
        Display mesh parameter steps; default from the voxel size.
    resolution : float, optional
        Display mesh vertices per smallest voxel spacing of the volume, > 0 (the napari
        plugin's live surfaces; default 1). Ignored where ``steps`` is used.
    order : {0, 1}
        Interpolation of the 3D texture.
    volume : str, optional
        Name of the entry of :attr:`Document.volumes` the surface samples (default: the
        viewer's first 3D image).
    channels : list of str
        Further volumes (names in :attr:`Document.volumes`) the flat view samples with it.
    flatten : FlattenSpec, optional
    display : DisplaySpec, optional
        The flat view's display orientation.
    """

    type: Literal["ruled"]
    curves: Annotated[list[Name], Field(min_length=1, max_length=1)]
    width: Positive
    theta: Degrees = 0.0

    def _domain(self):
        return (0.0, 1.0), (-0.5 * self.width, 0.5 * self.width)


class CoonsSpec(_SurfaceSpec):
    """A Coons surface through 2 or more ordered boundary curves (methods §3).

    Attributes
    ----------
    name : str
    type : "coons"
    curves : list of str
        Boundary curve names in order across the surface (2–256, no repeats).
    steps, resolution, order, volume, channels, flatten, display
        As for :class:`RuledSpec`. The focus ``v`` lies in ``[0, n_curves - 1]``.
    """

    type: Literal["coons"]
    curves: Annotated[list[Name], Field(min_length=2, max_length=MAX_COONS_CURVES)]

    def _domain(self):
        return (0.0, 1.0), (0.0, float(len(self.curves) - 1))

    @model_validator(mode="after")
    def _distinct(self):
        if len(set(self.curves)) != len(self.curves):
            raise ValueError("curves must not repeat a curve")
        if self.flatten is not None and self.flatten.method == "ruled":
            raise ValueError("flatten.method 'ruled' needs a ruled surface")
        return self


SurfaceSpec = Annotated[RuledSpec | CoonsSpec, Field(discriminator="type")]

Row4 = Annotated[list[Coord], Field(min_length=4, max_length=4)]


class VolumeSpec(_Model):
    """The volume a session was made on (see :mod:`.provenance`).

    Attributes
    ----------
    source : str
        The file or folder, relative to the document's folder when it is below it (else
        absolute), with ``/`` separators; or a sample name ``sample:phantom_small``.
    affine : 4 x 4 list of float
        Data index → world ``(z, y, x)`` matrix of level 0 (last row ``[0, 0, 0, 1]``).
    shape : list of int
        Level-0 shape, 3 spatial entries (and channels).
    dtype : str
        numpy dtype name, e.g. ``"uint8"``.
    units : str, optional
        World unit of the affine.
    """

    source: Annotated[
        str,
        StringConstraints(
            strict=True, min_length=1, max_length=4096, pattern=r"^[^\x00-\x1f\x7f]+$"
        ),
    ]
    affine: Annotated[list[Row4], Field(min_length=4, max_length=4)]
    shape: Annotated[
        list[Annotated[int, Field(strict=True, ge=1, le=10**9)]], Field(min_length=3, max_length=4)
    ]
    dtype: Annotated[str, StringConstraints(strict=True, pattern=r"^[a-z]+[0-9]*$", max_length=16)]
    units: Annotated[str, StringConstraints(strict=True, max_length=32)] | None = None

    @model_validator(mode="after")
    def _invertible(self):
        m = np.asarray(self.affine, dtype=np.float64)
        if not np.allclose(m[3], [0, 0, 0, 1]):
            raise ValueError(f"affine: the last row must be [0, 0, 0, 1], got {m[3].tolist()}")
        if abs(np.linalg.det(m[:3, :3])) < 1e-12:
            raise ValueError("affine: zero determinant (the voxel axes collapse)")
        return self


class VolumeEntry(_Model):
    """A volume (image layer) the session used, by layer name, with its record if known.

    Attributes
    ----------
    name : str
        The layer name; surfaces, CPRs, sections and channels refer to it.
    recorded : VolumeSpec, optional
        Its file or sample, geometry, shape, dtype and units (:mod:`.provenance`).
    """

    name: Name
    recorded: VolumeSpec | None = None


class CPRSpec(_Model):
    """A straightened CPR along a curve (:func:`~napari_curved_sections.straighten`).

    Attributes
    ----------
    curve : str
        The centerline (a curve name).
    volume : str, optional
        The volume sampled (a name in :attr:`Document.volumes`).
    width, pixel_size : float
        Band width and pixel size, world units (``pixel_size`` None: the voxel size).
    angle : float
        Rotation of the columns about the curve, degrees.
    slab : {"mean", "max", "min"}
    thickness : float
        Slab thickness, world units (0: one layer).
    order : {0, 1}
    up : [z, y, x], optional
        Start normal direction.
    """

    curve: Name
    volume: Name | None = None
    width: Positive = 40.0
    pixel_size: Positive | None = None
    angle: Degrees = 0.0
    slab: Literal["mean", "max", "min"] = "mean"
    thickness: NonNegative = 0.0
    order: Order = 1
    up: Vec3 | None = None


class SectionSpec(_Model):
    """A cross-section panel along a curve (:func:`~napari_curved_sections.cross_section`).

    Attributes
    ----------
    curve : str
    volume : str, optional
    s : float
        The section's arc length, world units.
    size, pixel_size : float
        Side of the square and pixel size (None: the voxel size).
    angle : float
    up : [z, y, x], optional
    labels : str, optional
        Name of the labels layer whose lumen is shown (not saved in the session: it is
        used when a layer of that name is open).
    label : int
    cpr : int, optional
        Index in :attr:`Document.cprs` of the CPR whose mouse moves the section.
    step : float, optional
        Keyboard step, world units.
    """

    curve: Name
    volume: Name | None = None
    s: NonNegative = 0.0
    size: Positive = 30.0
    pixel_size: Positive | None = None
    angle: Degrees = 0.0
    up: Vec3 | None = None
    labels: Name | None = None
    label: Annotated[int, Field(strict=True, ge=1, le=2**31 - 1)] = 1
    cpr: Annotated[int, Field(strict=True, ge=0, lt=MAX_VIEWS)] | None = None
    step: Positive | None = None


Face = Annotated[
    list[Annotated[int, Field(strict=True, ge=0, lt=MAX_MESH_VERTICES)]],
    Field(min_length=3, max_length=3),
]


class SheetSpec(_Model):
    """A surface found in a layer (methods §10.1–10.2): one label's boundary, the brightest
    sheet of an image, or a triangle mesh; rebuilt from its source layer on open.

    Attributes
    ----------
    name : str
        The textured Surface layer's name (unique among surfaces and sheets).
    type : {"labels", "image", "mesh"}
    source : str
        The labels, image or Surface (mesh) layer it was found in.
    source_volume : VolumeSpec, optional
        The labels or image layer's file or sample, geometry, shape and dtype.
    volume : str, optional
        The volume it is textured from (a name in :attr:`Document.volumes`).
    label : int
        ``type="labels"``: the label value.
    axis : {0, 1, 2}
    side : {"low", "high"}
    method : {"max", "mincost"}
    smoothing : float, optional
        World units (None: none beyond sub-voxel placement).
    resolution : float, optional
        Texture-mesh vertices per voxel.
    order : {0, 1}
    vertices, faces : optional
        ``type="mesh"``: the mesh in world ``(z, y, x)`` and its triangles (at most
        200 000 vertices, 400 000 faces), used when the source layer is not open.
    flatten : FlattenSpec, optional
        Its flat view (a mesh: ``parallel`` or ``radial``; focus in its ``(u, v)``).
    display : DisplaySpec, optional
    """

    name: Name
    type: Literal["labels", "image", "mesh"]
    source: Name
    source_volume: VolumeSpec | None = None
    volume: Name | None = None
    label: Annotated[int, Field(strict=True, ge=-(2**63), le=2**63 - 1)] | None = None
    axis: Literal[0, 1, 2] = 0
    side: Literal["low", "high"] = "low"
    method: Literal["max", "mincost"] = "max"
    smoothing: Positive | None = None
    resolution: Positive | None = None
    order: Order = 1
    vertices: Annotated[list[Vec3], Field(min_length=3, max_length=MAX_MESH_VERTICES)] | None = (
        None
    )
    faces: Annotated[list[Face], Field(min_length=1, max_length=MAX_MESH_FACES)] | None = None
    flatten: FlattenSpec | None = None
    display: DisplaySpec | None = None

    @model_validator(mode="after")
    def _consistent(self):
        if self.type == "labels" and self.label is None:
            raise ValueError("label: a labels surface needs its label value")
        if (self.vertices is None) != (self.faces is None):
            raise ValueError("vertices and faces: give both (a mesh) or neither")
        if self.vertices is not None:
            if self.type != "mesh":
                raise ValueError(f"vertices: only a mesh surface has them, not {self.type!r}")
            top = max(max(f) for f in self.faces)
            if top >= len(self.vertices):
                raise ValueError(
                    f"faces: vertex index {top} out of range (there are {len(self.vertices)})"
                )
        if self.flatten is not None and self.flatten.method not in ("parallel", "radial"):
            raise ValueError(
                f"flatten.method {self.flatten.method!r}: a surface from a {self.type} layer "
                "flattens by 'parallel' or 'radial'"
            )
        return self


class Document(_Model):
    """A session of surface definitions (the ``*.curved.json`` file).

    Attributes
    ----------
    format : "napari-curved-sections"
    version : 2
    units : str
        World unit of every coordinate, width and pixel size (e.g. ``"mm"``).
    curves : list of CurveSpec
    volumes : list of VolumeEntry
        The image layers used, by name, each with its file (or sample), geometry, shape,
        dtype and units when known: the napari reader links each surface to the viewer's
        layer of its volume's name, opens the recorded file when the viewer lacks it and
        warns (per volume) when it is gone or the open one differs; the CLI uses the
        affine for files without geometry.
    surfaces : list of RuledSpec or CoonsSpec
        Each refers to curves (and its volume and channels) by name.
    sheets : list of SheetSpec
        Surfaces found in a labels, image or mesh layer (no curves).
    cprs : list of CPRSpec
    sections : list of SectionSpec

    Examples
    --------
    >>> doc = Document(curves=[CurveSpec(name="c", points=[[0, 0, 0], [0, 0, 10.0]])],
    ...                surfaces=[RuledSpec(name="s", type="ruled", curves=["c"], width=4.0)])
    >>> Document.from_json(doc.to_json()) == doc
    True
    """

    format: Literal["napari-curved-sections"] = FORMAT
    version: Literal[2] = VERSION
    units: Annotated[str, StringConstraints(strict=True, max_length=32)] = "mm"
    # pydantic copies defaults per instance (ruff cannot see the base is a pydantic model)
    curves: Annotated[list[CurveSpec], Field(max_length=MAX_CURVES)] = []  # noqa: RUF012
    volumes: Annotated[list[VolumeEntry], Field(max_length=MAX_VOLUMES)] = []  # noqa: RUF012
    surfaces: Annotated[list[SurfaceSpec], Field(max_length=MAX_SURFACES)] = []  # noqa: RUF012
    cprs: Annotated[list[CPRSpec], Field(max_length=MAX_VIEWS)] = []  # noqa: RUF012
    sections: Annotated[list[SectionSpec], Field(max_length=MAX_VIEWS)] = []  # noqa: RUF012
    sheets: Annotated[list[SheetSpec], Field(max_length=MAX_SURFACES)] = []  # noqa: RUF012

    @model_validator(mode="after")
    def _names(self):
        _unique([c.name for c in self.curves], "curves")
        _unique([v.name for v in self.volumes], "volumes")
        _unique([s.name for s in self.surfaces], "surfaces")
        _unique([s.name for s in self.sheets], "sheets")
        both = {s.name for s in self.surfaces} & {s.name for s in self.sheets}
        if both:
            raise ValueError(f"sheets: name {_short(min(both))} is also a surface's")
        known = {c.name for c in self.curves}
        vols = {v.name for v in self.volumes}

        def check(ref, where, names, what):
            if ref is not None and ref not in names:
                raise ValueError(
                    f"{where}: unknown {what} {_short(ref)}; the document's {what}s are "
                    f"{_short(sorted(names))}"
                )

        for i, s in enumerate(self.surfaces):
            for j, ref in enumerate(s.curves):
                check(ref, f"surfaces[{i}].curves[{j}]", known, "curve")
            check(s.volume, f"surfaces[{i}].volume", vols, "volume")
            for j, ref in enumerate(s.channels):
                check(ref, f"surfaces[{i}].channels[{j}]", vols, "volume")
        for i, s in enumerate(self.sheets):
            check(s.volume, f"sheets[{i}].volume", vols, "volume")
        for kind, views in (("cprs", self.cprs), ("sections", self.sections)):
            for i, v in enumerate(views):
                check(v.curve, f"{kind}[{i}].curve", known, "curve")
                check(v.volume, f"{kind}[{i}].volume", vols, "volume")
        for i, sec in enumerate(self.sections):
            if sec.cpr is not None and sec.cpr >= len(self.cprs):
                raise ValueError(
                    f"sections[{i}].cpr: no CPR {sec.cpr}; the document has {len(self.cprs)}"
                )
        return self

    # ---- volumes ------------------------------------------------------------------------
    def volume_entry(self, name: str | None) -> VolumeEntry | None:
        """The entry of :attr:`volumes` called ``name`` (None for None or an unknown name)."""
        return next((v for v in self.volumes if v.name == name), None)

    @property
    def volume(self) -> str | None:
        """Name of the first volume (version 1's one volume of the session), or None."""
        return self.volumes[0].name if self.volumes else None

    @property
    def source_volume(self) -> VolumeSpec | None:
        """The first recorded volume (version 1's ``source_volume``), or None."""
        return next((v.recorded for v in self.volumes if v.recorded is not None), None)

    # ---- JSON --------------------------------------------------------------------------
    def to_json(self, *, indent: int | None = 1) -> str:
        """The document as JSON text (floats exactly, via ``repr``; ``None`` fields and empty
        lists of views, volumes and channels omitted)."""
        data = self.model_dump(exclude_none=True)
        for key in ("volumes", "cprs", "sections", "sheets"):
            if not data[key]:
                del data[key]
        for s in data["surfaces"]:
            if not s["channels"]:
                del s["channels"]
        data["surfaces"] = [
            {k: s[k] for k in sorted(s, key=_SURFACE_KEYS.index)} for s in data["surfaces"]
        ]
        text = json.dumps(data, indent=indent, allow_nan=False)
        # one line per innermost list of numbers (a point, a focus, a step pair)
        return _INNER_LIST.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text)

    @classmethod
    def from_json(cls, text: str | bytes, *, source: str = "document") -> Document:
        """Parse and validate JSON text.

        Parameters
        ----------
        text : str or bytes
            The document (bytes are decoded as UTF-8).
        source : str
            Prefix of error messages (e.g. the file name).

        Raises
        ------
        DocumentError
            For anything that is not a valid document (version 1 is migrated to 2).
        """
        if len(text) > MAX_BYTES:
            raise DocumentError(f"{source}: larger than {MAX_BYTES} bytes; not a document")
        try:
            if isinstance(text, (bytes, bytearray)):
                text = bytes(text).decode("utf-8")
            if _depth(text) > MAX_DEPTH:
                raise DocumentError(f"JSON nested deeper than {MAX_DEPTH} levels")
            data = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_pairs)
        except DocumentError as exc:
            raise DocumentError(f"{source}: {exc}") from None
        except (ValueError, RecursionError) as exc:  # JSONDecodeError, UnicodeDecodeError
            raise DocumentError(f"{source}: not valid JSON: {_clip(str(exc), 120)}") from None
        return cls.from_data(data, source=source)

    @classmethod
    def from_data(cls, data: Any, *, source: str = "document") -> Document:
        """Validate already-parsed JSON data (dicts, lists, str, int, float, bool, None)."""
        if not isinstance(data, dict):
            raise DocumentError(f"{source}: the top level must be a JSON object")
        if data.get("format") != FORMAT:
            raise DocumentError(
                f"{source}: format: expected {FORMAT!r}, got {_short(data.get('format'))}; "
                "not a napari-curved-sections document",
                [("format", "wrong format")],
            )
        version = data.get("version")
        if version not in READS or type(version) is not int:
            raise DocumentError(
                f"{source}: version: unsupported document version {_short(version)}; this "
                "version of napari-curved-sections reads versions "
                + ", ".join(str(v) for v in READS),
                [("version", "unsupported version")],
            )
        flood = _point_errors(data, MAX_ERRORS)
        if flood:
            head = "; ".join(f"{loc}: {msg}" for loc, msg in flood[:MAX_ERRORS_SHOWN])
            more = len(flood) - MAX_ERRORS_SHOWN
            tail = f" (and {more} more error{'s' if more > 1 else ''})" if more > 0 else ""
            if len(flood) >= MAX_ERRORS:
                tail = f" (and more errors: validation stopped at the first {MAX_ERRORS})"
            raise DocumentError(f"{source}: {head}{tail}", flood)
        old = version == 1
        data = migrate(data)
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            err = _from_validation(exc, source)
            raise (_v1_paths(err) if old else err) from None
        except (ValueError, TypeError, RecursionError) as exc:  # defensive: never leak others
            raise DocumentError(f"{source}: {_clip(str(exc), 200)}") from None

    # ---- building ---------------------------------------------------------------------
    def curve(self, name: str) -> CurveSpec:
        """The curve called ``name`` (``KeyError`` if absent)."""
        for c in self.curves:
            if c.name == name:
                return c
        raise KeyError(name)

    def surface(self, name: str) -> RuledSpec | CoonsSpec:
        """The surface definition called ``name`` (``KeyError`` if absent)."""
        for s in self.surfaces:
            if s.name == name:
                return s
        raise KeyError(name)

    def build_curves(self) -> dict:
        """``{name: MarkerCurve}`` for every curve (``DocumentError`` if one is degenerate)."""
        from ..geometry import MarkerCurve

        out = {}
        for i, c in enumerate(self.curves):
            try:
                out[c.name] = MarkerCurve(np.asarray(c.points, dtype=np.float64))
            except ValueError as exc:
                raise DocumentError(
                    f"curves[{i}].points: {exc}", [(f"curves[{i}].points", str(exc))]
                ) from None
        return out

    def build_surfaces(self) -> dict:
        """``{name: RuledSurface | CoonsSurface}`` for every surface, in document order.

        Raises
        ------
        DocumentError
            When a surface cannot be built from valid fields (e.g. two Coons curves with
            the same end points), naming ``surfaces[i]``.
        """
        from ..geometry import CoonsSurface, RuledSurface

        curves = self.build_curves()
        out = {}
        for i, s in enumerate(self.surfaces):
            try:
                if s.type == "ruled":
                    out[s.name] = RuledSurface(curves[s.curves[0]], s.width, s.theta)
                else:
                    out[s.name] = CoonsSurface([curves[n] for n in s.curves])
            except ValueError as exc:
                raise DocumentError(
                    f"surfaces[{i}]: {exc}", [(f"surfaces[{i}]", str(exc))]
                ) from None
        return out


def migrate(data: dict) -> dict:
    """Version-1 document data as version 2 (version 2 is returned as it is).

    Version 1 had one volume for the session: ``volume`` (the layer name) and
    ``source_volume`` (its record). They become ``volumes[0]`` (named ``volume``, or after
    the recorded file when there was no name) and every surface's ``volume``. Anything else
    is kept as it is, so validation still names every bad field.
    """
    if data.get("version") != 1:
        return data
    out = dict(data)
    out["version"] = VERSION
    name = out.pop("volume", None)
    record = out.pop("source_volume", None)
    if name is None and record is None:
        return out
    if name is None:
        src = record.get("source") if isinstance(record, dict) else None
        name = _stem(src) if isinstance(src, str) else "volume"
    entry = {"name": name}
    if record is not None:
        entry["recorded"] = record
    out["volumes"] = [entry]
    surfaces = out.get("surfaces")
    if isinstance(surfaces, list):
        out["surfaces"] = [
            {**s, "volume": name} if isinstance(s, dict) and "volume" not in s else s
            for s in surfaces
        ]
    return out


#: where version 1's fields are after :func:`migrate` -> their names in the file
_V1_FIELDS = (("volumes[0].recorded", "source_volume"), ("volumes[0].name", "volume"))


def _v1_paths(err: DocumentError) -> DocumentError:
    """``err`` of a migrated version-1 document, naming the fields as that file does."""

    def back(text: str) -> str:
        for new, old in _V1_FIELDS:
            text = text.replace(new, old)
        return text

    return DocumentError(back(str(err)), [(back(p), m) for p, m in err.errors])


def _stem(source: str) -> str:
    """A layer-like name for a recorded source: its file name without the extension."""
    base = source.removeprefix("sample:").rstrip("/").rsplit("/", 1)[-1]
    for ext in (".nii.gz", ".ome.zarr", ".zarr", ".nii", ".nrrd", ".tif", ".tiff"):
        if base.lower().endswith(ext):
            base = base[: -len(ext)]
            break
    return _clip(base or "volume", 128)


# ---- files ---------------------------------------------------------------------------
def save_document(doc: Document, path) -> None:
    """Write ``doc`` to ``path`` as UTF-8 JSON (conventionally ``*.curved.json``).

    Atomic (:func:`._files.atomic_write_text`): the text goes to an unpredictable
    temporary file in the same directory, then is renamed into place, so a crash never
    leaves half a document behind. An existing file keeps its permissions; when ``path``
    is a symlink, the link is kept and the file it points to is replaced.
    """
    if not isinstance(doc, Document):
        raise TypeError(f"doc must be a Document, got {type(doc).__name__}")
    atomic_write_text(path, doc.to_json() + "\n")


def load_document(path) -> Document:
    """Read and validate a ``*.curved.json`` document.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Document

    Raises
    ------
    DocumentError
        The file cannot be read, is not a regular file (a FIFO or device would block),
        exceeds 50 MB, or is not a valid document (version 1 or 2); the message starts with the
        file name and names the bad field.
    """
    name = os.fspath(path)
    try:
        raw = read_regular_file(name, MAX_BYTES)
    except (OSError, TypeError, ValueError) as exc:
        raise DocumentError(f"{name}: cannot read: {exc}") from None
    return Document.from_json(raw, source=os.path.basename(str(name)) or str(name))


# ---- helpers ------------------------------------------------------------------------
def _reject_constant(token: str):
    raise DocumentError(f"the JSON constant {token} is not allowed (numbers must be finite)")


def _pairs(pairs: list[tuple[str, Any]]) -> dict:
    out = {}
    for key, value in pairs:
        if key in out:
            raise DocumentError(f"duplicate key {_short(key)} in a JSON object")
        out[key] = value
    return out


def _point_errors(data: dict, limit: int) -> list[tuple[str, str]]:
    """The first ``limit`` control points that are not ``[z, y, x]`` of JSON numbers.

    A cheap scan before the model's validation, which lists every bad element (three per
    point) and would take minutes and gigabytes on a document of millions of them.
    """
    errors = []
    curves = data.get("curves")
    if not isinstance(curves, list):
        return errors
    for i, curve in enumerate(curves[: MAX_CURVES + 1]):
        points = curve.get("points") if isinstance(curve, dict) else None
        if not isinstance(points, list) or _all_points(points):
            continue
        for j, p in enumerate(points):
            if isinstance(p, list) and len(p) == 3:
                bad = [k for k, x in enumerate(p) if isinstance(x, _NOT_NUMBERS)]
                if not bad:
                    continue
                j = f"{j}][{bad[0]}"
                what = f"Input should be a valid number (got {_short(p[bad[0]])})"
            elif isinstance(p, list) or isinstance(p, (*_NOT_NUMBERS, int, float)):
                what = f"a point must be a list of 3 numbers [z, y, x] (got {_short(p)})"
            else:
                continue  # a tuple or an array: the model's own validation decides
            errors.append((f"curves[{i}].points[{j}]", what))
            if len(errors) >= limit:
                return errors
    return errors


#: JSON values that are never a coordinate (bool before int: it is one in Python).
_NOT_NUMBERS = (str, bool, type(None), dict, list)


def _all_points(points: list) -> bool:
    """Every item is a list of 3 JSON numbers (the fast test of valid data)."""
    flat = [x for p in points if type(p) is list and len(p) == 3 for x in p]
    return len(flat) == 3 * len(points) and set(map(type, flat)) <= {int, float}


def _depth(text: str) -> int:
    """Largest bracket nesting outside strings (a cheap, linear guard before parsing)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return 0
    from ._kernels import json_depth

    return int(json_depth(np.frombuffer(text.encode("utf-8", "replace"), dtype=np.uint8)))


def _unique(names: list[str], where: str) -> None:
    seen = {}
    for i, n in enumerate(names):
        if n in seen:
            raise ValueError(
                f"{where}[{i}].name: duplicate name {_short(n)} (also {where}[{seen[n]}])"
            )
        seen[n] = i


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("ruled", "coons") and out.startswith("surfaces[") and out.endswith("]"):
            continue  # the discriminated-union tag: the type is in the document already
        elif part.startswith(("function-", "list[", "float", "tuple[")):
            continue
        else:
            out += f".{part}" if out else str(part)
    return out


def _from_validation(exc: ValidationError, source: str) -> DocumentError:
    errors = []
    for e in exc.errors(include_url=False):
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] not in ("value_error", "missing", "union_tag_invalid"):
            msg += f" (got {_short(e.get('input'))})"
        errors.append((_loc(e["loc"]), msg))
    head = "; ".join(f"{loc}: {msg}" if loc else msg for loc, msg in errors[:MAX_ERRORS_SHOWN])
    more = len(errors) - MAX_ERRORS_SHOWN
    tail = f" (and {more} more error{'s' if more > 1 else ''})" if more > 0 else ""
    return DocumentError(f"{source}: {head}{tail}", errors)


def _short(value: Any, limit: int = 60) -> str:
    """A bounded repr for messages (hostile inputs may be huge)."""
    if isinstance(value, (dict, list)) and len(value) > 8:
        text = f"<{type(value).__name__} of {len(value)}>"
    else:
        try:
            text = repr(value)
        except (ValueError, RecursionError):  # e.g. ints beyond the str-digits limit
            text = f"<{type(value).__name__}>"
    if isinstance(value, float) and not math.isfinite(value):
        text = str(value)
    return _clip(text, limit)


def _clip(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."
