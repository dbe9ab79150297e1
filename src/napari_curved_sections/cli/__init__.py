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
An integer grey volume keeps its dtype in ``image.tif`` (the interpolated floats are in
``image_float.tif``). Every surface of the document is either written or named on a
``skipped:`` line (stderr) with the reason. The volume is always the one on the command
line; the document's recorded volume is only compared with it.

Outputs (:mod:`.outputs`): each surface folder is written beside its target and renamed
into place when complete, and holds a marker; a folder is replaced only when the marker
says the CLI wrote it and everything in it (a surface named like a user's file or an
input's entry is refused, never deleted); ``--out`` may not be, be inside, or contain an
input; the output tree is locked for the run (``--out X`` and ``--out X/sheet`` cannot run
at once), with nothing left behind; leftovers of a killed run are swept or rolled back;
folders follow the umask; surface names that map to one folder name get ``-2``, ``-3`` …
suffixes (a ``note:`` line), Windows device names and separators are replaced.

Exit status: 0 on success, 2 on bad input (one ``error: ...`` line on stderr, no
traceback), 3 when a surface lies mostly outside the volume (inside fraction below
``--min-inside``, default 0.5: one ``error:`` line per such surface, naming it and how much
misses — or that its voxels are NaN/inf —, after every surface is written), 1 on an
internal error, 130 when interrupted (SIGINT), 143 on SIGTERM. ``--memory-budget`` bounds
the chunk bytes held at once and every estimated allocation of the pipeline (grids,
meshes, distortion, images). ``--scheduler ADDRESS`` runs the chunk reads on a
dask.distributed cluster (connected within ``--connect-timeout``, :mod:`.scheduler`); a
progress bar is drawn on stderr only when it is a terminal. The console script's
``plugin.app.main`` mounts this with :func:`add_flatten_parser`;
``python -m napari_curved_sections.cli flatten ...`` and :func:`main` run it directly.
"""

from __future__ import annotations

import argparse
import types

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
    one_line_error,
    positive_float,
)
from .flatten import add_flatten_parser, run_flatten

__all__ = [
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_OUTSIDE",
    "EXIT_TERMINATED",
    "EXIT_USAGE",
    "UsageError",
    "add_flatten_parser",
    "build_parser",
    "byte_size",
    "finite_float",
    "main",
    "one_line_error",
    "positive_float",
    "run_flatten",
]


def build_parser() -> argparse.ArgumentParser:
    """A stand-alone parser with the ``flatten`` sub-command (for ``main`` and tests)."""
    parser = argparse.ArgumentParser(
        prog="napari-curved-sections", description="napari-curved-sections batch tools"
    )
    parser.error = types.MethodType(one_line_error, parser)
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
