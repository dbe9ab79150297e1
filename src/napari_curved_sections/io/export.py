"""Export a flat view so a measurement can be reproduced outside napari.

For one :class:`~napari_curved_sections.sampling.FlatImage` (and its flat mesh) this writes

* ``image`` — the sampled values ``(H, W)`` or ``(H, W, C)`` (a TIFF with C samples per
  pixel: photometric RGB for 3-channel uint8 colour, else minisblack with extra samples;
  an OME-Zarr with a ``c`` axis) — in the volume's integer dtype when asked, the float
  samples then in ``image_float`` —, ``mask`` (uint8, 1 inside the mesh and the volume),
* ``distortion`` — per-pixel ``D`` of the pixel's flat triangle ``(H, W)`` float64, NaN
  off the mesh,
* ``coords`` — the pixel → 3D map ``(H, W, 3)`` float64: world ``(z, y, x)`` of each pixel
  centre, NaN off the mesh,

as TIFF (tifffile; ``XResolution``/``YResolution`` in pixels per centimetre for metric
units, and a JSON description with ``pixel_size``, ``units``, ``origin``) and/or one
OME-Zarr (zarr v3, OME-NGFF 0.5 ``multiscales`` with ``scale`` and ``translation``
coordinate transformations), plus the 3D surface mesh (PLY, OBJ: :mod:`.mesh`) and a
``flat.json`` sidecar describing every file and convention.

Pixel ``(r, c)`` is centred on the flat point ``origin + (r, c) * pixel_size`` (world
units); a distance between two pixels on the surface is the distance of their ``coords``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..flatten.distortion import distortion_map
from ..units import ome_unit, unit_cm
from .mesh import flat_image_texcoords, write_obj, write_ply

__all__ = ["distortion_map", "export_flat_view", "write_ome_zarr", "write_tiff"]

FORMATS = ("tiff", "zarr")
MESHES = ("ply", "obj")


def write_tiff(
    path,
    data,
    *,
    pixel_size: float,
    units: str = "mm",
    origin=(0.0, 0.0),
    metadata=None,
    photometric: str = "minisblack",
    frames: bool = False,
):
    """Write one 2D map (or, with ``frames``, a stack of them) as TIFF with its pixel size.

    Parameters
    ----------
    path : str or os.PathLike
    data : ndarray, shape (H, W) or (H, W, S)
        Written as is (``S`` samples per pixel); bool is written as uint8.
    pixel_size : float
        World units per pixel.
    units : str
        World unit. For metric units the resolution tags are pixels per centimetre
        (``ResolutionUnit`` = CENTIMETER); otherwise pixels per unit with no unit.
    origin : (float, float)
        Flat ``(row, col)`` position of pixel (0, 0)'s centre, world units.
    metadata : dict, optional
        Extra JSON-serializable entries for the description.
    photometric : {"minisblack", "rgb", "auto"}
        ``"rgb"`` needs ``(H, W, 3)``; ``"auto"`` is RGB for ``(H, W, 3)`` uint8 data, else
        minisblack.
    frames : bool
        ``data`` is ``(T, H, W[, S])``: one page per frame of a time series (axes ``TYX``).

    Notes
    -----
    The JSON ``ImageDescription`` (``tifffile.TiffFile(...).shaped_metadata[0]``) holds
    ``pixel_size``, ``units`` and ``origin`` exactly.
    """
    import tifffile

    arr = np.asarray(data)
    if arr.dtype == bool:
        arr = arr.astype(np.uint8)
    photometric = _photometric(photometric, arr[0] if frames else arr)
    cm = unit_cm(units)
    if cm is not None:
        res = 1.0 / (pixel_size * cm)
        unit = tifffile.RESUNIT.CENTIMETER
    else:
        res = 1.0 / pixel_size
        unit = tifffile.RESUNIT.NONE
    meta = {
        "pixel_size": float(pixel_size),
        "units": units,
        "origin": [float(o) for o in origin],
        **({"axes": "TYX" + "S" * (arr.ndim - 3)} if frames else {}),
        **(metadata or {}),
    }
    tifffile.imwrite(
        os.fspath(path),
        arr,
        photometric=photometric,
        planarconfig="contig" if arr.ndim - frames == 3 else None,
        resolution=(res, res),
        resolutionunit=unit,
        metadata=meta,
    )


def _photometric(photometric: str, arr: np.ndarray) -> str:
    rgb_like = arr.ndim == 3 and arr.shape[-1] == 3
    if photometric == "auto":
        return "rgb" if rgb_like and arr.dtype == np.uint8 else "minisblack"
    if photometric == "rgb" and not rgb_like:
        raise ValueError(
            f"an RGB TIFF needs (H, W, 3) data, got shape {arr.shape}; a volume with "
            f"{arr.shape[-1] if arr.ndim == 3 else 1} channel(s) is not RGB (write it "
            "minisblack: one sample per channel)"
        )
    if photometric not in ("rgb", "minisblack"):
        raise ValueError(f"photometric must be 'auto', 'rgb' or 'minisblack', got {photometric!r}")
    return photometric


def ome_image_attrs(name, space, unit, scale, origin, *, channels=False, time=False) -> dict:
    """The ``ome`` attribute (OME-NGFF 0.5) of a one-level image whose array is ``0``.

    Axes ``space`` (spatial, in ``unit``) with ``scale`` and ``translation`` = ``origin``;
    with ``channels`` a ``c`` axis comes first (scale 1, translation 0), and with ``time``
    a ``t`` axis before it (one step per frame).
    """
    axes = [{"name": n, "type": "space", "unit": unit} for n in space]
    scale, shift = [float(v) for v in scale], [float(o) for o in origin]
    if channels:
        axes = [{"name": "c", "type": "channel"}, *axes]
        scale, shift = [1.0, *scale], [0.0, *shift]
    if time:
        axes = [{"name": "t", "type": "time"}, *axes]
        scale, shift = [1.0, *scale], [0.0, *shift]
    return {
        "version": "0.5",
        "multiscales": [
            {
                "name": name,
                "axes": axes,
                "datasets": [
                    {
                        "path": "0",
                        "coordinateTransformations": [
                            {"type": "scale", "scale": scale},
                            {"type": "translation", "translation": shift},
                        ],
                    }
                ],
            }
        ],
    }


def write_ome_zarr(
    path,
    maps: dict,
    *,
    pixel_size: float,
    units: str = "mm",
    origin=(0.0, 0.0),
    metadata=None,
    frames=(),
):
    """Write flat-view maps into one OME-Zarr (zarr v3, OME-NGFF 0.5).

    Parameters
    ----------
    path : str or os.PathLike
        Directory to create (e.g. ``flat.ome.zarr``); replaced if it exists.
    maps : dict of str to ndarray
        Each ``(H, W)`` or ``(H, W, C)`` array becomes the sub-group ``name`` holding one
        multiscale image (array ``name/0``, axes ``y, x`` or ``c, y, x``: channels are
        moved first).
    pixel_size, units, origin
        As in :func:`write_tiff`; written as ``scale`` and ``translation``.
    metadata : dict, optional
        Stored under the root attribute ``"napari-curved-sections"``.
    frames : sequence of str
        Names of the maps that are ``(T, H, W[, C])`` stacks of a time series: axes
        ``t, [c,] y, x``.
    """
    import zarr

    unit = ome_unit(units)
    root = zarr.open_group(os.fspath(path), mode="w", zarr_format=3)
    for name, data in maps.items():
        arr = np.asarray(data)
        if arr.dtype == bool:
            arr = arr.astype(np.uint8)
        time = name in frames
        channels = arr.ndim - time == 3
        if channels:
            arr = np.moveaxis(arr, -1, int(time))
        group = root.create_group(name)
        chunks = tuple(
            min(s, c) for s, c in zip(arr.shape, (1, 3, 1024, 1024)[-arr.ndim :], strict=True)
        )
        z = group.create_array("0", shape=arr.shape, dtype=arr.dtype, chunks=chunks)
        z[...] = arr
        group.attrs["ome"] = ome_image_attrs(
            name, ("y", "x"), unit, [float(pixel_size)] * 2, origin, channels=channels, time=time
        )
    root.attrs["napari-curved-sections"] = {
        "pixel_size": float(pixel_size),
        "units": units,
        "origin": [float(o) for o in origin],
        "maps": list(maps),
        **(metadata or {}),
    }


def export_flat_view(
    directory,
    image,
    flat,
    *,
    dist=None,
    units: str = "mm",
    formats=("tiff",),
    meshes=MESHES,
    metadata=None,
    photometric: str = "auto",
    dtype=None,
    frames=None,
) -> dict:
    """Write a flat view's image, distortion and coordinate maps and its 3D mesh.

    Parameters
    ----------
    directory : str or os.PathLike
        Created if missing; files inside are overwritten.
    image : FlatImage
        From :func:`extract_texture` on ``flat``.
    flat : FlatMesh
        The flat mesh the image was sampled from.
    dist : Distortion, optional
        ``distortion(flat)``; computed when omitted.
    units : str
        World unit (``"mm"`` …).
    formats : sequence of {"tiff", "zarr"}
        Raster formats: ``image.tif``, ``mask.tif``, ``distortion.tif``, ``coords.tif``
        and/or ``flat.ome.zarr`` (groups ``image``, ``mask``, ``distortion``, ``coords``).
    meshes : sequence of {"ply", "obj"}
        ``surface.ply`` (binary, vertex ``u, v, flat_row, flat_col``, face ``D``) and/or
        ``surface.obj`` (``vt`` = position in the flat image).
    metadata : dict, optional
        Extra JSON-serializable entries for ``flat.json`` and the file metadata.
    photometric : {"auto", "rgb", "minisblack"}
        Of ``image.tif`` (see :func:`write_tiff`; "auto": RGB for 3-channel uint8).
    dtype : numpy.dtype, optional
        The volume's dtype. When it is an integer (or bool) dtype and the image holds
        interpolated floats, ``image`` is written in it (rounded, clipped; 0 off the mask)
        so a uint8 or int16 scan stays uint8 / int16, and the float samples are written
        beside it as ``image_float``.
    frames : sequence of ndarray, optional
        The image of every frame of a time series (each like ``image.data``; the mask and
        maps are those of ``image``): ``image.tif`` and the zarr ``image`` become one stack
        with a ``t`` axis first.

    Returns
    -------
    dict of str to pathlib.Path
        Every file written, by role (``"image"``, ``"coords"``, ``"zarr"``, ``"ply"``,
        ``"sidecar"`` …).
    """
    bad = set(formats) - set(FORMATS) | set(meshes) - set(MESHES)
    if bad:
        raise ValueError(f"unknown export formats {sorted(bad)}; choose from {FORMATS + MESHES}")
    _photometric(photometric, np.asarray(image.data))  # refuse before writing anything
    if dist is None:
        from ..flatten import distortion

        dist = distortion(flat)
    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    px, origin = float(image.pixel_size), [float(o) for o in image.origin]
    data = np.asarray(image.data) if frames is None else np.stack(frames)
    maps = {"image": data}
    if dtype is not None and np.dtype(dtype).kind in "uib" and data.dtype.kind == "f":
        from ..sampling.colour import keep_dtype

        maps = {"image": keep_dtype(data, dtype), "image_float": data}
    maps = {
        **maps,
        "mask": np.asarray(image.mask).astype(np.uint8),
        "distortion": distortion_map(image, dist),
        "coords": np.asarray(image.coords, dtype=np.float64),
    }
    info = {
        "format": "napari-curved-sections flat view",
        "version": 1,
        "pixel_size": px,
        "units": units,
        "origin": origin,
        "shape": list(image.shape),
        **({"frames": len(frames)} if frames is not None else {}),
        "method": getattr(flat, "method", ""),
        "distortion_mean": _finite_or_none(dist.mean),
        "distortion_max": _finite_or_none(dist.max),
        "conventions": (
            "pixel (r, c) centre = flat point origin + (r, c) * pixel_size (world units); "
            "coords[r, c] = world (z, y, x) of that centre, NaN off the mesh; distortion = D "
            "of the pixel's flat triangle (1 = isometric), NaN off the mesh; mask = 1 where "
            "the pixel is on the mesh and inside the volume; mesh x y z = world x y z"
        ),
        **(metadata or {}),
    }
    written = {}
    # the maps holding one image per frame (the others are those of the first frame)
    stacked = tuple(k for k in ("image", "image_float") if k in maps) if frames is not None else ()
    if "tiff" in formats:
        for name, arr in maps.items():
            path = out_dir / f"{name}.tif"
            write_tiff(
                path,
                arr,
                pixel_size=px,
                units=units,
                origin=origin,
                metadata={"map": name},
                photometric=photometric if name == "image" else "minisblack",
                frames=name in stacked,
            )
            written[name] = path
    if "zarr" in formats:
        path = out_dir / "flat.ome.zarr"
        write_ome_zarr(
            path,
            maps,
            pixel_size=px,
            units=units,
            origin=origin,
            metadata=info,
            frames=stacked,
        )
        written["zarr"] = path
    if "ply" in meshes:
        path = out_dir / "surface.ply"
        write_ply(path, flat, face_distortion=dist.per_face)
        written["ply"] = path
    if "obj" in meshes:
        path = out_dir / "surface.obj"
        write_obj(path, flat, texcoords=flat_image_texcoords(flat, image))
        written["obj"] = path
    sidecar = out_dir / "flat.json"
    info["files"] = {k: v.name for k, v in written.items()}
    sidecar.write_text(json.dumps(info, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    written["sidecar"] = sidecar
    return written


def _finite_or_none(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None
