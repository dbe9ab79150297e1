"""The ``flatten`` sub-command: a document's surfaces over a volume, written to ``--out``.

See :mod:`napari_curved_sections.cli` for the outputs, the summary lines and the exit
statuses.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
import types
from pathlib import Path

from ._common import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_OUTSIDE,
    EXIT_TERMINATED,
    EXIT_USAGE,
    UsageError,
    byte_size,
    finite_float,
    fraction,
    line,
    one_line_error,
    positive_float,
    seconds,
    shown,
)
from .outputs import locked, safe_name, staged_dir, sweep, unique_dirs

__all__ = ["add_flatten_parser", "run_flatten"]


def _frame(text: str):
    """A frame index or ``all`` (argparse type)."""
    if text == "all":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a frame index or 'all', got {text!r}") from None


def add_flatten_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``flatten`` sub-command to an argparse ``subparsers`` object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers()``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser; its ``func`` default is :func:`run_flatten`, so a caller runs
        ``args.func(args)`` and exits with the returned status.
    """
    p = subparsers.add_parser(
        "flatten",
        help="flatten the surfaces of a *.curved.json document over a volume (no GUI)",
        description=(
            "Flatten surfaces of a *.curved.json document over VOLUME and write, per surface, "
            "DIR/<name>/{image,mask,distortion,coords}.tif (and/or flat.ome.zarr), "
            "surface.ply, surface.obj and flat.json; one summary line per surface on stdout."
        ),
    )
    p.error = types.MethodType(one_line_error, p)
    p.add_argument("document", metavar="SURFACE.curved.json", help="the surface document")
    p.add_argument(
        "volume",
        metavar="VOLUME",
        help="NIfTI (.nii, .nii.gz), DICOM series folder, zarr / OME-Zarr directory, TIFF, "
        ".npy, or sample:phantom_small / sample:phantom_large / sample:phantom_colour",
    )
    p.add_argument(
        "--frame",
        type=_frame,
        metavar="K|all",
        help="frame of a 4D NIfTI / DICOM series (default 0); all: one flat image per frame, "
        "written as one stack with a t axis",
    )
    p.add_argument(
        "--series", metavar="UID|DESCRIPTION|INDEX", help="series of a multi-series DICOM folder"
    )
    p.add_argument(
        "--min-inside",
        type=fraction,
        default=0.5,
        metavar="F",
        help="least share of a surface's pixels inside the volume (default 0.5); below it "
        "the surface is reported and the exit status is 3",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--surface",
        action="append",
        metavar="NAME",
        help="surface to flatten (repeatable); default: every surface with a flattening "
        "definition (every surface when --method is given)",
    )
    p.add_argument(
        "--method",
        choices=("parallel", "radial", "ruled", "bennis"),
        help="override the document's flattening method",
    )
    p.add_argument(
        "--pixel-size", type=positive_float, metavar="PX", help="flat pixel size, world units"
    )
    p.add_argument(
        "--focus", type=finite_float, nargs=2, metavar=("U", "V"), help="focus parameters"
    )
    p.add_argument(
        "--objective",
        choices=("distortion", "curvedness"),
        help="parallel planes without a normal: least measured distortion (default) or the "
        "thesis's curvedness heuristic",
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="dask.distributed scheduler, e.g. tcp://host:8786"
    )
    p.add_argument(
        "--connect-timeout",
        type=seconds,
        default=10.0,
        metavar="SECONDS",
        help="hard deadline for connecting to --scheduler, handshake included (default 10)",
    )
    p.add_argument(
        "--memory-budget", type=byte_size, metavar="BYTES", help="chunk bytes held at once"
    )
    p.add_argument(
        "--missing-chunks",
        choices=("error", "fill"),
        default="error",
        help="chunk files absent from a zarr volume: error = exit 3 naming them (an "
        "interrupted copy), fill = read them as the fill value (a sparse array; default error)",
    )
    p.add_argument("--level", type=int, metavar="L", help="pyramid level to sample")
    p.add_argument(
        "--scale", type=positive_float, nargs=3, metavar=("Z", "Y", "X"), help="voxel size"
    )
    p.add_argument(
        "--translate", type=finite_float, nargs=3, metavar=("Z", "Y", "X"), help="volume origin"
    )
    p.add_argument(
        "--format",
        default="tiff",
        metavar="LIST",
        help="comma-separated raster formats: tiff, zarr (default tiff)",
    )
    p.add_argument(
        "--photometric",
        choices=("auto", "rgb", "minisblack"),
        default="auto",
        help="image.tif of a multichannel volume: rgb (3 channels), minisblack (one sample "
        "per channel); auto = rgb for 3-channel uint8 (default)",
    )
    p.add_argument("--no-mesh", action="store_true", help="do not write surface.ply/.obj")
    p.add_argument("--json", action="store_true", help="print each summary as a JSON line")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="tracebacks for internal errors")
    p.set_defaults(func=run_flatten)
    return p


def run_flatten(args: argparse.Namespace) -> int:
    """Run ``flatten`` for parsed arguments; returns the exit status (0, 1, 2, 3, 130, 143)."""
    from .outputs import Terminated, sigterm_as_interrupt

    try:
        with sigterm_as_interrupt():
            missed = _flatten(args)
    except Terminated:
        sys.stderr.write("error: terminated\n")
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return EXIT_INTERRUPTED
    except MemoryError:
        sys.stderr.write(
            "error: out of memory; use a larger --pixel-size or a smaller --memory-budget\n"
        )
        return EXIT_USAGE
    except UsageError as exc:
        sys.stderr.write(f"error: {line(exc)}\n")
        return EXIT_USAGE
    except (ValueError, OSError) as exc:  # DocumentError is a ValueError
        sys.stderr.write(f"error: {line(exc)}\n")
        return EXIT_USAGE
    except Exception as exc:
        if getattr(args, "debug", False):
            raise
        if _numeric_failure(exc):
            sys.stderr.write(
                f"error: the input is degenerate or unsupported ({type(exc).__name__}: "
                f"{line(exc)[:200]}); check the surface's curves and the volume's dtype\n"
            )
            return EXIT_USAGE
        sys.stderr.write(
            f"error: internal error ({type(exc).__name__}: {line(exc)}); rerun with --debug "
            "and report it\n"
        )
        return EXIT_INTERNAL
    return EXIT_OUTSIDE if missed else EXIT_OK


def _numeric_failure(exc: BaseException) -> bool:
    """A linear-algebra or numba typing failure: bad input, never shown raw (exit 2)."""
    import numpy as np

    return isinstance(exc, np.linalg.LinAlgError) or type(exc).__module__.startswith("numba")


def _flatten(args) -> list:
    """Flatten every selected surface; returns the summaries of those mostly outside and
    the error lines of those that read absent zarr chunks (both: exit 3)."""
    from .._budget import output_budget
    from ..io import DocumentError, load_document
    from ..io.volumes import open_volume
    from .outputs import OutputConflict, check_replaceable

    formats = tuple(f.strip() for f in args.format.split(",") if f.strip())
    bad = set(formats) - {"tiff", "zarr"}
    if bad or not formats:
        raise UsageError(f"--format must list tiff and/or zarr, got {args.format!r}")
    doc = load_document(args.document)
    jobs, skipped = _select(doc, args)
    out = _out_dir(args.out)
    _refuse_overlap(out, args)
    with output_budget(args.memory_budget) if args.memory_budget else contextlib.nullcontext():
        vol = _open(open_volume, args)  # a .nii.gz is read whole: checked against it
    first = vol.frame(0)  # the geometry of every frame (--frame all)
    if getattr(args, "photometric", "auto") == "rgb":
        from ..sampling.colour import check_rgb

        check_rgb(first.levels[0].shape, f"volume {vol.source!r} (--photometric rgb)")
    affine = _geometry(first, doc, args)
    units = doc.units or vol.units or ""
    if vol.units and doc.units and vol.units != doc.units:
        raise UsageError(
            f"the document is in {doc.units!r} but the volume is in {vol.units!r}; convert one "
            "(or pass --scale in document units)"
        )
    surfaces = doc.build_surfaces()
    dirs, renamed = unique_dirs(name for name, _ in jobs)
    for name, d in renamed:
        sys.stderr.write(f"note: surface {name!r} is written to {d!r} (its name collides)\n")
    budget = output_budget(args.memory_budget) if args.memory_budget else contextlib.nullcontext()
    missed, incomplete = [], []
    with (
        locked(out),
        budget,
        _scheduler(args.scheduler, getattr(args, "connect_timeout", 10.0)) as client,
    ):
        for note in sweep(out):
            sys.stderr.write(f"note: {note}\n")
        for name, _ in jobs:  # refuse before computing anything
            try:
                check_replaceable(out / dirs[name])
            except OutputConflict as exc:
                raise UsageError(f"surface {name!r}: {exc}") from None
        for name, spec in jobs:
            absent = _absent(vol)
            try:
                summary = _one(
                    name, surfaces[name], spec, vol, affine, units, out, args, client,
                    target=out / dirs[name],
                )  # fmt: skip
            except DocumentError:
                raise
            except MemoryError:
                raise UsageError(
                    f"surface {name!r}: out of memory; use a larger --pixel-size, larger steps "
                    "or a smaller --memory-budget"
                ) from None
            except OSError as exc:
                raise UsageError(
                    f"surface {name!r}: cannot write {str(out / dirs[name])!r}: {line(exc)}"
                ) from None
            except ValueError as exc:
                why = "degenerate geometry: " if _numeric_failure(exc) else ""
                raise UsageError(f"surface {name!r}: {why}{line(exc)}") from None
            if args.json:
                print(json.dumps(summary), flush=True)
            else:
                print(_format(summary), flush=True)
            if summary["inside"] < args.min_inside:
                missed.append(summary)
            if _absent(vol) > absent:
                incomplete.append(_absent_note(name, vol, _absent(vol) - absent, args))
    for name, why in skipped:
        sys.stderr.write(f"skipped: surface {name!r}: {why}\n")
    for s in missed:
        sys.stderr.write(f"error: surface {s['surface']!r} {_miss_reason(s, vol, args)}\n")
    for note in incomplete:
        sys.stderr.write(note)
    return missed + [n for n in incomplete if n.startswith("error")]


def _absent(vol) -> int:
    """Chunk files of a zarr volume found absent so far (0 for other formats)."""
    return vol.missing_chunks.count if vol.missing_chunks is not None else 0


def _absent_note(name, vol, n, args) -> str:
    """The line for ``n`` chunk files a surface read that were absent (methods §11)."""
    eg = ", ".join(vol.missing_chunks.examples())
    if args.missing_chunks == "fill":
        return (
            f"note: surface {name!r}: {n} chunk file(s) absent from {vol.source!r} "
            f"(e.g. {eg}) read as the fill value (--missing-chunks fill)\n"
        )
    return (
        f"error: surface {name!r} read {n} chunk file(s) absent from {vol.source!r} (e.g. "
        f"{eg}) as the fill value: an interrupted copy lacks chunks of data, a sparse zarr "
        "omits chunks equal to the fill value; copy the volume again, or pass "
        "--missing-chunks fill if it is sparse\n"
    )


#: numpy's words for a header that disagrees with its data, and what they mean.
_MISMATCH = {
    "cannot reshape": "its header's shape does not match the data it holds",
    "could not be broadcast": "its header's shape does not match the data it holds",
    "could not convert string": "a number in its header is not a number",
    "determinant": "its geometry (affine) is singular: voxel axes of zero length or parallel",
    "singular matrix": "its geometry (affine) is singular: voxel axes of zero length or parallel",
}


def _open(open_volume, args):
    """``open_volume`` for ``args.volume``; every failure one line naming the file."""
    name = str(args.volume)
    try:
        return open_volume(name, frame=args.frame, series=args.series)
    except UsageError:
        raise
    except MemoryError as exc:
        raise UsageError(
            f"volume {name!r}: {line(exc) if str(exc) else 'out of memory'} while reading its "
            "header or index (does it declare a far larger volume than the file holds?)"
        ) from None
    except RecursionError:
        raise UsageError(f"volume {name!r}: its metadata is nested too deeply to read") from None
    except (ValueError, OSError, TypeError, KeyError, IndexError) as exc:
        msg = line(exc)
        why = next((v for k, v in _MISMATCH.items() if k in msg.lower()), None)
        if why is not None:
            msg = f"{why} ({msg[:160]})"
        if name in msg or os.path.basename(name) in msg:
            raise UsageError(msg) from None
        raise UsageError(f"volume {name!r}: {msg}") from None


def _miss_reason(s: dict, vol, args) -> str:
    """Why a surface's image is mostly empty: NaN/inf voxels or the volume missed."""
    if s.get("finite_pixels") == 0 and s.get("nonfinite"):
        return (
            f"samples only NaN/inf voxels of {vol.source} ({s['nonfinite']} px masked): the "
            "volume's values are not finite there (e.g. a NIfTI scl_slope overflow); check "
            "the volume's data"
        )
    return (
        f"misses the volume: {100 * (1 - s['inside']):.1f}% of its pixels lie outside "
        f"{vol.source} (inside {100 * s['inside']:.1f}%, --min-inside "
        f"{100 * args.min_inside:g}%); check the volume and its geometry (--scale / --translate)"
    )


def _refuse_overlap(out: Path, args) -> None:
    """``--out`` may be neither an input, nor inside one, nor contain one."""
    real_out = os.path.realpath(out)
    inputs = [("document", args.document)]
    if not str(args.volume).startswith("sample:"):
        inputs.append(("volume", args.volume))
    for what, path in inputs:
        real = os.path.realpath(path)
        if real_out == real:
            how = "is"
        elif _inside(real_out, real):
            how = "is inside"
        elif _inside(real, real_out):
            how = "contains"
        else:
            continue
        raise UsageError(
            f"--out {str(out)!r} {how} the {what} {str(path)!r}; write the outputs to a folder "
            "apart from the inputs"
        )


def _inside(path: str, folder: str) -> bool:
    return path != folder and os.path.commonpath([path, folder]) == folder


def _geometry(vol, doc, args):
    """The data index → world affine to sample with (file, document record or flags)."""
    import numpy as np

    from ..io.provenance import geometry_differences, spatial_shape

    rec = doc.source_volume
    if args.scale is not None or args.translate is not None:
        m = np.eye(4)
        m[:3, :3] = np.diag(args.scale if args.scale is not None else vol.scale)
        m[:3, 3] = args.translate if args.translate is not None else vol.translate
        return m
    if vol.has_geometry:
        if rec is not None:
            diff = geometry_differences(
                rec, affine=vol.affine, shape=vol.shape, dtype=vol.levels[0].dtype
            )
            if diff:
                sys.stderr.write(
                    f"warning: {vol.source} differs from the document's volume "
                    f"{rec.source!r}: {'; '.join(diff)}\n"
                )
        return vol.affine
    if rec is not None and spatial_shape(rec.shape) == spatial_shape(vol.shape):
        return np.asarray(rec.affine, dtype=float)
    if rec is not None:
        sys.stderr.write(
            f"warning: {vol.source} has no geometry and its shape {vol.shape[:3]} is not the "
            f"document's volume's {spatial_shape(rec.shape)}; sampling with 1 voxel = 1 unit "
            "(pass --scale / --translate)\n"
        )
    return vol.affine


def _select(doc, args) -> tuple[list, list]:
    """``([(surface name, FlattenSpec)], [(surface name, why it is skipped)])`` from the
    document and the overrides: every surface of the document is in one of the two."""
    from pydantic import ValidationError

    from ..io import DocumentError
    from ..io.document import CoonsSpec, RuledSpec, _from_validation
    from ..spec import FlattenSpec

    names = args.surface or [
        s.name for s in doc.surfaces if s.flatten is not None or args.method is not None
    ]
    if not names:
        raise UsageError(
            f"{args.document}: no surface has a flattening definition; pass --method and "
            "--pixel-size (and --surface NAME)"
        )
    skipped = [
        (
            s.name,
            "not selected (--surface)"
            if args.surface
            else f"no saved flattening; pass --surface {s.name!r} --method METHOD "
            "--pixel-size PX to flatten it",
        )
        for s in doc.surfaces
        if s.name not in names
    ]
    jobs = []
    for name in names:
        try:
            surf = doc.surface(name)
        except KeyError:
            known = ", ".join(s.name for s in doc.surfaces) or "none"
            raise UsageError(
                f"no surface {name!r} in {args.document} (surfaces: {known})"
            ) from None
        if surf.flatten is None and args.method is None:
            raise UsageError(f"surface {name!r} has no flattening definition; pass --method")
        if surf.flatten is None and args.pixel_size is None:
            raise UsageError(f"surface {name!r} has no pixel size; pass --pixel-size")
        # the flags are FlattenSpec fields by name; a new method drops what does not apply
        changes = {
            "method": args.method,
            "pixel_size": args.pixel_size,
            "focus": None if args.focus is None else [float(f) for f in args.focus],
            "objective": args.objective,
        }
        changes = {k: v for k, v in changes.items() if v is not None}
        try:
            fl = (surf.flatten or FlattenSpec(method=args.method)).replace(**changes)
        except ValueError as exc:
            raise UsageError(f"surface {name!r} with the command-line options: {exc}") from None
        data = {**surf.model_dump(exclude_none=True), "flatten": fl.model_dump(exclude_none=True)}
        model = RuledSpec if surf.type == "ruled" else CoonsSpec
        try:
            jobs.append((name, model.model_validate(data).flatten))
        except ValidationError as exc:
            err = _from_validation(exc, f"surface {name!r} with the command-line options")
            raise DocumentError(str(err), err.errors) from None
    return jobs, skipped


@contextlib.contextmanager
def _scheduler(address, timeout: float = 10.0):
    if address is None:
        yield None
        return
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError(
            "--scheduler needs the 'distributed' package (pip install distributed)"
        ) from None
    import logging

    # distributed installs its own handlers: its logs (tracebacks of a failed handshake
    # included) are silenced for the run, so a failure is the one error line
    loggers = [logging.getLogger(n) for n in ("distributed", "asyncio", "tornado")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    from .scheduler import connect

    try:
        try:
            client = connect(address, timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(
                f"cannot connect to the dask scheduler at {address!r}: {line(exc)}"
            ) from None
        try:
            yield client
        finally:
            client.close()
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def _interactive(args) -> bool:
    return not args.quiet and sys.stderr.isatty()


def _progress(args, client):
    """dask's progress bar for the chunk reads (local schedulers, terminal only)."""
    if client is not None or not _interactive(args):
        return contextlib.nullcontext()
    from dask.diagnostics import ProgressBar

    return ProgressBar(out=sys.stderr, minimum=1.0)


def _status(args, text: str | None) -> None:
    """One self-overwriting status line on a terminal (``None`` clears it)."""
    if _interactive(args):
        sys.stderr.write("\r\x1b[K" + (text or ""))
        sys.stderr.flush()


def _one(name, surface, spec, vol, affine, units, out, args, client, target=None) -> dict:
    from ..flatten import distortion, flatten
    from ..flatview import texture_from_spec
    from ..io import export_flat_view

    t0 = time.perf_counter()
    _status(args, f"{name}: flattening ({spec.method})...")
    flat = flatten(surface, spec)
    dist = distortion(flat)
    t1 = time.perf_counter()
    _status(args, f"{name}: sampling the volume...")
    frames = [vol.frame(k).levels for k in range(vol.n_frames)] if vol.time_axis else None
    with _progress(args, client):
        images = [
            texture_from_spec(
                flat,
                levels,
                spec,
                affine=affine,
                memory_budget=args.memory_budget,
                level=args.level,
            )
            for levels in (frames or [vol.levels])
        ]
    image = images[0]
    t2 = time.perf_counter()
    target = out / safe_name(name) if target is None else target
    _status(args, f"{name}: writing {target}...")
    meta = {"surface": name, "document": str(args.document), "volume": vol.source}
    with staged_dir(target) as staging:  # complete or absent, never half-written
        export_flat_view(
            staging,
            image,
            flat,
            dist=dist,
            units=units,
            formats=tuple(f.strip() for f in args.format.split(",") if f.strip()),
            meshes=() if args.no_mesh else ("ply", "obj"),
            metadata=meta,
            photometric=getattr(args, "photometric", "auto"),
            dtype=vol.levels[0].dtype,
            frames=[im.data for im in images] if frames else None,
        )
    t3 = time.perf_counter()
    _status(args, None)
    stats = image.read_stats
    h, w = image.shape
    return {
        "surface": name,
        "method": spec.method,
        "height": int(h),
        "width": int(w),
        "pixel_size": float(image.pixel_size),
        "units": units,
        "level": int(image.level),
        "d_mean": float(dist.mean),
        "d_max": float(dist.max),
        "inside": float(image.mask.sum() / max(1, int((image.face >= 0).sum()))),
        "finite_pixels": int(image.mask.sum()),
        "bytes_read": None if stats is None or stats.in_memory else int(stats.bytes),
        "chunks_read": None if stats is None or stats.in_memory else int(stats.chunks),
        "nonfinite": 0 if stats is None else int(stats.nonfinite),
        "seconds": round(t3 - t0, 3),
        "seconds_flatten": round(t1 - t0, 3),
        "seconds_sample": round(t2 - t1, 3),
        "out": str(target),
    }


def _format(s: dict) -> str:
    read = (
        f"read {s['bytes_read'] / 2**20:.1f} MiB ({s['chunks_read']} chunks)"
        if s["bytes_read"] is not None
        else "read in memory"
    )
    nan = f"  {s['nonfinite']} px NaN/inf voxels masked" if s.get("nonfinite") else ""
    return (
        f"{shown(s['surface'])}: {s['method']} {s['height']}x{s['width']} px {s['pixel_size']:g} "
        f"{s['units']}  D mean {s['d_mean']:.4f} max {s['d_max']:.4f}  "
        f"inside {100 * s['inside']:.1f}%{nan}  {read}  {s['seconds']:.2f} s  "
        f"-> {shown(s['out'])}"
    )


def _out_dir(text: str) -> Path:
    """``--out`` as a path: refuse an empty one (it would write into the current directory)
    and an existing non-directory."""
    if not text or not text.strip():
        raise UsageError("--out is empty; give the output directory, e.g. --out out/")
    out = Path(text)
    if out.is_symlink() and not out.exists():
        raise UsageError(
            f"--out {text!r} is a symbolic link to {os.readlink(out)!r}, which does not "
            "exist; create that folder or choose another --out"
        )
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {text!r} exists and is not a directory")
    return out
