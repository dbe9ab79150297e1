"""The ``*.curved.json`` document: a versioned, validated record of surface definitions.

A document holds marker curves (control points in world units, napari order ``(z, y, x)``),
the ruled and Coons surfaces built on them (by curve name), and for each surface an
optional flattening definition (method, focus, plane, steps, pixel size, interpolation,
slab). It is plain JSON, read with :func:`load_document` / :meth:`Document.from_json` and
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

Example
-------
.. code-block:: json

    {"format": "napari-curved-sections", "version": 1, "units": "mm",
     "curves": [{"name": "aorta", "points": [[10.0, 20.0, 30.0], [12.0, 25.0, 31.0]]}],
     "surfaces": [{"name": "cpr", "type": "ruled", "curves": ["aorta"], "width": 40.0,
                   "flatten": {"method": "ruled", "pixel_size": 0.5}}]}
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
    Order,
    Positive,
    Steps,
    StrictModel,
    Vec3,
)
from ..spec import FlattenSpec
from ._files import atomic_write_text, read_regular_file

FORMAT = "napari-curved-sections"
VERSION = 1
#: Largest document read, bytes.
MAX_BYTES = 50 * 1024 * 1024
#: Largest JSON nesting accepted by the parser (the schema itself needs 5 levels).
MAX_DEPTH = 32
MAX_CURVES = 1000
MAX_SURFACES = 1000
MAX_POINTS = 100_000
MAX_COONS_CURVES = 256
MAX_ERRORS_SHOWN = 3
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
    "flatten",
]
_INNER_LIST = re.compile(r"\[\s+([^\[\]{}\"]*?)\s+\]")

__all__ = [
    "CoonsSpec",
    "CurveSpec",
    "Document",
    "DocumentError",
    "FlattenSpec",
    "RuledSpec",
    "VolumeSpec",
    "load_document",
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


class _SurfaceSpec(_Model):
    name: Name
    steps: Steps | None = None
    resolution: Positive | None = None
    order: Order = 1
    flatten: FlattenSpec | None = None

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
    flatten : FlattenSpec, optional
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
    steps, resolution, order, flatten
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


class Document(_Model):
    """A session of surface definitions (the ``*.curved.json`` file).

    Attributes
    ----------
    format : "napari-curved-sections"
    version : 1
    units : str
        World unit of every coordinate, width and pixel size (e.g. ``"mm"``).
    volume : str, optional
        Name of the image (layer) the surfaces were built on: a hint for the napari
        reader, which links the surfaces to the viewer's layer of that name if there is
        one (otherwise to the first image layer).
    source_volume : VolumeSpec, optional
        The volume's file (or sample), geometry, shape, dtype and units: the napari reader
        opens it when the viewer lacks it and warns when the open volume differs; the CLI
        uses its affine for files without geometry.
    curves : list of CurveSpec
    surfaces : list of RuledSpec or CoonsSpec
        Each refers to curves by name.

    Examples
    --------
    >>> doc = Document(curves=[CurveSpec(name="c", points=[[0, 0, 0], [0, 0, 10.0]])],
    ...                surfaces=[RuledSpec(name="s", type="ruled", curves=["c"], width=4.0)])
    >>> Document.from_json(doc.to_json()) == doc
    True
    """

    format: Literal["napari-curved-sections"] = FORMAT
    version: Literal[1] = VERSION
    units: Annotated[str, StringConstraints(strict=True, max_length=32)] = "mm"
    volume: Name | None = None
    source_volume: VolumeSpec | None = None
    # pydantic copies defaults per instance (ruff cannot see the base is a pydantic model)
    curves: Annotated[list[CurveSpec], Field(max_length=MAX_CURVES)] = []  # noqa: RUF012
    surfaces: Annotated[list[SurfaceSpec], Field(max_length=MAX_SURFACES)] = []  # noqa: RUF012

    @model_validator(mode="after")
    def _names(self):
        _unique([c.name for c in self.curves], "curves")
        _unique([s.name for s in self.surfaces], "surfaces")
        known = {c.name for c in self.curves}
        for i, s in enumerate(self.surfaces):
            for j, ref in enumerate(s.curves):
                if ref not in known:
                    raise ValueError(
                        f"surfaces[{i}].curves[{j}]: unknown curve {_short(ref)}; the "
                        f"document's curves are {_short(sorted(known))}"
                    )
        return self

    # ---- JSON --------------------------------------------------------------------------
    def to_json(self, *, indent: int | None = 1) -> str:
        """The document as JSON text (floats exactly, via ``repr``; ``None`` fields omitted)."""
        data = self.model_dump(exclude_none=True)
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
            For anything that is not a valid version-1 document.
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
        if version != VERSION or type(version) is not int:
            raise DocumentError(
                f"{source}: version: unsupported document version {_short(version)}; this "
                f"version of napari-curved-sections reads version {VERSION}",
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
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise _from_validation(exc, source) from None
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
        exceeds 50 MB, or is not a valid version-1 document; the message starts with the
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
            if type(p) is list and len(p) == 3 and all(type(x) in (int, float) for x in p):
                continue
            if type(p) is not list or len(p) != 3:
                what = f"a point must be a list of 3 numbers [z, y, x] (got {_short(p)})"
            else:
                k = next(k for k, x in enumerate(p) if type(x) not in (int, float))
                j = f"{j}][{k}"
                what = f"Input should be a valid number (got {_short(p[k])})"
            errors.append((f"curves[{i}].points[{j}]", what))
            if len(errors) >= limit:
                return errors
    return errors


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
