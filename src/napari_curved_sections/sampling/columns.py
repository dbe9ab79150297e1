"""Read a volume column-wise along one axis, chunk by chunk (methods §9.3).

A height field needs, per column along ``axis``, either the whole column (the brightest
sheet) or only its part up to the first boundary (a label seen from one side).
:class:`ColumnReader` splits the two other (lateral) axes into tiles — the volume's own
chunks for dask and zarr arrays, :data:`NUMPY_TILE` blocks for numpy — and reads a tile's
chunks along ``axis`` one group at a time, in the order the caller asks, each chunk once
(the ``read_chunks`` path of :mod:`.chunks`: culled dask graphs, aligned zarr slices).
Blocks come back with ``axis`` first: ``(n_axis_part, n_lat1, n_lat2)``, lateral axes in
their (z, y, x) order.
"""

from __future__ import annotations

import numpy as np

from .chunks import ReadStats, as_volume, read_chunks

#: Tile edge used for in-memory (numpy) volumes, voxels: lateral and along the axis.
NUMPY_TILE = (64, 256)


class ColumnReader:
    """Tiles of a 3D volume, read along ``axis``.

    Parameters
    ----------
    volume : ndarray, dask array or zarr-like
        3D ``(z, y, x)``.
    axis : {0, 1, 2}
    name : str
        Argument name for error messages.

    Attributes
    ----------
    lateral : (int, int)
        The two other axes, in order.
    edges : list of 3 ndarray
        Chunk boundaries along each axis (``edges[d][k]`` to ``edges[d][k + 1]``).
    stats : ReadStats
        Chunks and bytes read so far.
    """

    def __init__(self, volume, axis: int, name: str = "volume"):
        vol = as_volume(volume, name)
        if vol.channels is not None:
            raise ValueError(
                f"{name} must be a 3D (z, y, x) volume, got shape {tuple(vol.array.shape)}; "
                "pass one channel"
            )
        self.vol = vol
        self.axis = int(axis)
        self.lateral = tuple(d for d in range(3) if d != self.axis)
        if vol.in_memory:
            chunks = []
            for d, n in enumerate(vol.shape):
                step = NUMPY_TILE[0] if d == self.axis else NUMPY_TILE[1]
                chunks.append((step,) * (n // step) + ((n % step,) if n % step else ()))
        else:
            chunks = vol.chunks
        self.edges = [np.concatenate([[0], np.cumsum(c)]).astype(np.int64) for c in chunks]
        self.stats = ReadStats(in_memory=vol.in_memory)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.vol.shape

    @property
    def n_axis_chunks(self) -> int:
        return len(self.edges[self.axis]) - 1

    def tiles(self):
        """Lateral tiles ``(ka, kb)``: chunk indices along ``lateral[0]`` and ``lateral[1]``."""
        a, b = self.lateral
        for ka in range(len(self.edges[a]) - 1):
            for kb in range(len(self.edges[b]) - 1):
                yield ka, kb

    def tile_slices(self, tile) -> tuple[slice, slice]:
        """Index ranges of a tile along the two lateral axes."""
        out = []
        for d, k in zip(self.lateral, tile, strict=True):
            out.append(slice(int(self.edges[d][k]), int(self.edges[d][k + 1])))
        return tuple(out)

    def axis_range(self, k: int) -> tuple[int, int]:
        e = self.edges[self.axis]
        return int(e[k]), int(e[k + 1])

    def read(self, tile, ks) -> np.ndarray:
        """The tile's chunks ``ks`` (contiguous, increasing axis-chunk indices), axis first."""
        ks = list(ks)
        vol = self.vol
        if vol.in_memory:
            lo, hi = self.axis_range(ks[0])[0], self.axis_range(ks[-1])[1]
            sl = [None, None, None]
            sl[self.axis] = slice(lo, hi)
            sa, sb = self.tile_slices(tile)
            sl[self.lateral[0]], sl[self.lateral[1]] = sa, sb
            block = vol.array[tuple(sl)][..., 0]
        else:
            idx = np.empty((3, len(ks)), dtype=np.int64)
            idx[self.axis] = ks
            idx[self.lateral[0]] = tile[0]
            idx[self.lateral[1]] = tile[1]
            starts = [e[:-1] for e in self.edges]
            sizes = [np.diff(e) for e in self.edges]
            blocks = read_chunks(vol, idx[0], idx[1], idx[2], starts, sizes)
            nbytes = sum(int(b.nbytes) for b in blocks)
            self.stats.add(
                [
                    np.ravel_multi_index(tuple(idx[:, i]), [len(e) - 1 for e in self.edges])
                    for i in range(len(ks))
                ],
                nbytes,
            )
            block = np.concatenate([np.asarray(b)[..., 0] for b in blocks], axis=self.axis)
        return np.moveaxis(block, self.axis, 0)
