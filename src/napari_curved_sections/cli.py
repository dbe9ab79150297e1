"""Batch command line: ``napari-curved-sections flatten DOCUMENT VOLUME --out DIR``.

Flattens the surfaces of a ``*.curved.json`` document over a (possibly huge, chunked)
volume without any GUI, and writes for each surface the flat-view exports of
:func:`~napari_curved_sections.io.export_flat_view` into ``DIR/<surface name>/``, printing
one summary line per surface on stdout::

    chest_wall: parallel 121x719 px 0.5 mm  D mean 1.0808 max 1.2150  inside 66.5%
      read 6.0 MiB (6 chunks)  0.61 s  -> out/chest_wall            (one line)

The volume's geometry comes from the file (NIfTI, DICOM, OME-Zarr: the full data index →
world affine, so oblique scans sample correctly); for files without geometry (``.npy``,
plain zarr) the document's recorded volume affine is used; ``--scale`` / ``--translate``
override both. ``inside`` is the share of the surface's pixels that lie inside the volume.

Exit status: 0 on success, 2 on bad input (one ``error: ...`` line on stderr, no
traceback), 3 when a surface lies mostly outside the volume (inside fraction below
``--min-inside``, default 0.5: one ``error:`` line per such surface, naming it and how much
misses, after every surface is written), 1 on an internal error, 130 when interrupted
(SIGINT), 143 on SIGTERM. Each surface is written to a temporary sibling directory and
renamed into place when complete; ``--out`` is locked for the run (a second run into it
refuses); surface names that map to one directory name get ``-2``, ``-3`` … suffixes (a
``note:`` line on stderr). ``--scheduler ADDRESS`` runs the chunk reads on a
dask.distributed cluster (connected within ``--connect-timeout``); a progress bar is drawn
on stderr only when it is a terminal. The console script's ``plugin.app.main`` mounts this
with :func:`add_flatten_parser`; ``python -m napari_curved_sections.cli flatten ...`` and
:func:`main` run it directly.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import sys
import time
import types
from pathlib import Path

from ._outputs import locked, safe_name, staged_dir, unique_dirs

__all__ = ["add_flatten_parser", "main", "run_flatten"]

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_OUTSIDE = 0, 1, 2, 3
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143
_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*([kmgt]i?b?|b)?\s*$", re.IGNORECASE)
_FACTOR = {"": 1, "b": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}


class UsageError(ValueError):
    """Bad input: reported as one ``error:`` line with exit status 2."""


def byte_size(text: str) -> int:
    """Parse ``"1073741824"``, ``"512M"``, ``"2GiB"``, ``"1.5g"`` into bytes."""
    m = _SIZE.match(text)
    if not m:
        raise argparse.ArgumentTypeError(f"not a byte size: {text!r} (e.g. 512M, 2G)")
    unit = (m.group(2) or "").lower()
    factor = _FACTOR[unit[:1]] if unit else 1
    if "i" in unit:
        factor = 1024 ** ("kmgt".index(unit[0]) + 1)
    value = int(float(m.group(1)) * factor)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"byte size must be > 0, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite float > 0 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """A finite float (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if value != value or abs(value) == float("inf"):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _fraction(text: str) -> float:
    """A number in [0, 1] (argparse type)."""
    value = finite_float(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text!r}")
    return value


def _frame(text: str):
    """A frame index >= 0 or ``all`` (argparse type)."""
    if text == "all":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a frame index or 'all', got {text!r}") from None


def _one_line_error(self, message):
    """argparse error without the usage block: one line, exit status 2."""
    sys.stderr.write(f"error: {message} (see {self.prog} --help)\n")
    sys.exit(EXIT_USAGE)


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
    p.error = types.MethodType(_one_line_error, p)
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
        type=_fraction,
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
        type=positive_float,
        default=10.0,
        metavar="SECONDS",
        help="hard deadline for connecting to --scheduler, handshake included (default 10)",
    )
    p.add_argument(
        "--memory-budget", type=byte_size, metavar="BYTES", help="chunk bytes held at once"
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
    """Run ``flatten`` for parsed arguments; returns the exit status (0, 1, 2 or 130)."""
    from ._outputs import Terminated, sigterm_as_interrupt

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
        sys.stderr.write(f"error: {_line(exc)}\n")
        return EXIT_USAGE
    except (ValueError, OSError) as exc:  # DocumentError is a ValueError
        sys.stderr.write(f"error: {_line(exc)}\n")
        return EXIT_USAGE
    except Exception as exc:
        if getattr(args, "debug", False):
            raise
        if _numeric_failure(exc):
            sys.stderr.write(
                f"error: the input is degenerate or unsupported ({type(exc).__name__}: "
                f"{_line(exc)[:200]}); check the surface's curves and the volume's dtype\n"
            )
            return EXIT_USAGE
        sys.stderr.write(
            f"error: internal error ({type(exc).__name__}: {_line(exc)}); rerun with --debug "
            "and report it\n"
        )
        return EXIT_INTERNAL
    return EXIT_OUTSIDE if missed else EXIT_OK


def _numeric_failure(exc: BaseException) -> bool:
    """A linear-algebra or numba typing failure: bad input, never shown raw (exit 2)."""
    import numpy as np

    return isinstance(exc, np.linalg.LinAlgError) or type(exc).__module__.startswith("numba")


def _line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _flatten(args) -> list:
    """Flatten every selected surface; returns the summaries of those mostly outside."""
    from .io import DocumentError, load_document
    from .io.volumes import open_volume

    formats = tuple(f.strip() for f in args.format.split(",") if f.strip())
    bad = set(formats) - {"tiff", "zarr"}
    if bad or not formats:
        raise UsageError(f"--format must list tiff and/or zarr, got {args.format!r}")
    doc = load_document(args.document)
    jobs = _select(doc, args)
    vol = open_volume(args.volume, frame=args.frame, series=args.series)
    first = vol.frame(0)  # the geometry of every frame (--frame all)
    if getattr(args, "photometric", "auto") == "rgb":
        from .sampling.colour import check_rgb

        check_rgb(first.levels[0].shape, f"volume {vol.source!r} (--photometric rgb)")
    affine = _geometry(first, doc, args)
    units = doc.units or vol.units or ""
    if vol.units and doc.units and vol.units != doc.units:
        raise UsageError(
            f"the document is in {doc.units!r} but the volume is in {vol.units!r}; convert one "
            "(or pass --scale in document units)"
        )
    surfaces = doc.build_surfaces()
    out = _out_dir(args.out)
    dirs, renamed = unique_dirs(name for name, _ in jobs)
    for name, d in renamed:
        sys.stderr.write(f"note: surface {name!r} is written to {d!r} (its name collides)\n")
    missed = []
    with locked(out), _scheduler(args.scheduler, getattr(args, "connect_timeout", 10.0)) as client:
        for name, spec in jobs:
            try:
                summary = _one(
                    name, surfaces[name], spec, vol, affine, units, out, args, client,
                    target=out / dirs[name],
                )  # fmt: skip
            except DocumentError:
                raise
            except ValueError as exc:
                why = "degenerate geometry: " if _numeric_failure(exc) else ""
                raise UsageError(f"surface {name!r}: {why}{_line(exc)}") from None
            if args.json:
                print(json.dumps(summary), flush=True)
            else:
                print(_format(summary), flush=True)
            if summary["inside"] < args.min_inside:
                missed.append(summary)
    for s in missed:
        sys.stderr.write(
            f"error: surface {s['surface']!r} misses the volume: {100 * (1 - s['inside']):.1f}% "
            f"of its pixels lie outside {vol.source} (inside {100 * s['inside']:.1f}%, "
            f"--min-inside {100 * args.min_inside:g}%); check the volume and its geometry "
            "(--scale / --translate)\n"
        )
    return missed


def _geometry(vol, doc, args):
    """The data index → world affine to sample with (file, document record or flags)."""
    import numpy as np

    from .io.provenance import geometry_differences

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
    if rec is not None and tuple(rec.shape[:3]) == vol.shape[:3]:
        return np.asarray(rec.affine, dtype=float)
    if rec is not None:
        sys.stderr.write(
            f"warning: {vol.source} has no geometry and its shape {vol.shape[:3]} is not the "
            f"document's volume's {tuple(rec.shape[:3])}; sampling with 1 voxel = 1 unit "
            "(pass --scale / --translate)\n"
        )
    return vol.affine


def _select(doc, args) -> list:
    """``[(surface name, FlattenSpec)]`` from the document and the overrides."""
    from pydantic import ValidationError

    from .io import DocumentError
    from .io.document import CoonsSpec, RuledSpec, _from_validation
    from .spec import FlattenSpec

    names = args.surface or [
        s.name for s in doc.surfaces if s.flatten is not None or args.method is not None
    ]
    if not names:
        raise UsageError(
            f"{args.document}: no surface has a flattening definition; pass --method and "
            "--pixel-size (and --surface NAME)"
        )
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
    return jobs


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

    if not logging.getLogger("distributed").handlers:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)  # one error line, no logs
    from ._scheduler import connect

    try:
        client = connect(address, timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(
            f"cannot connect to the dask scheduler at {address!r}: {_line(exc)}"
        ) from None
    try:
        yield client
    finally:
        client.close()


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
    from .flatten import distortion, flatten
    from .flatview import texture_from_spec
    from .io import export_flat_view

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
    target = out / _safe(name) if target is None else target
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
        f"{s['surface']}: {s['method']} {s['height']}x{s['width']} px {s['pixel_size']:g} "
        f"{s['units']}  D mean {s['d_mean']:.4f} max {s['d_max']:.4f}  "
        f"inside {100 * s['inside']:.1f}%{nan}  {read}  {s['seconds']:.2f} s  -> {s['out']}"
    )


def _safe(name: str) -> str:
    """A directory name for a surface name (no separators, never '.' or '..')."""
    return safe_name(name)


def _out_dir(text: str) -> Path:
    """``--out`` as a path: refuse an empty one (it would write into the current directory)
    and an existing non-directory."""
    if not text or not text.strip():
        raise UsageError("--out is empty; give the output directory, e.g. --out out/")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {text!r} exists and is not a directory")
    return out


def build_parser() -> argparse.ArgumentParser:
    """A stand-alone parser with the ``flatten`` sub-command (for ``main`` and tests)."""
    parser = argparse.ArgumentParser(
        prog="napari-curved-sections", description="napari-curved-sections batch tools"
    )
    parser.error = types.MethodType(_one_line_error, parser)
    sub = parser.add_subparsers(dest="command", required=True)
    add_flatten_parser(sub)
    return parser


def main(argv=None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``) and run; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2, already printed)
        return int(exc.code or 0)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
