"""Write a DICOM series with pydicom from a volume and its world affine (test helper).

Independent of the reader: geometry goes straight from the world affine to DICOM tags by
the standard's definitions (IPP of pixel (0, 0), IOP = row direction then column direction
in LPS, PixelSpacing = [row spacing, column spacing]).
"""

from __future__ import annotations

import numpy as np
import pydicom
from pydicom.dataset import FileDataset, FileMetaDataset
from pydicom.uid import CTImageStorage, ExplicitVRLittleEndian, generate_uid


def world_to_lps(world_affine) -> np.ndarray:
    """Index ``(s, r, c)`` → LPS of a data index → world ``(S, A, R)`` affine."""
    ras = np.asarray(world_affine, float)[[2, 1, 0, 3]]
    return np.diag([-1.0, -1.0, 1.0, 1.0]) @ ras


def write_series(
    folder,
    volume,
    world_affine,
    *,
    description="test series",
    modality="MR",
    slope=1.0,
    intercept=0.0,
    shuffle_seed=0,
    skip=(),
    uid=None,
    extra=None,
    sop_class=CTImageStorage,
):
    """Write ``volume`` ``(s, r, c)`` as one file per slice; returns the written paths.

    InstanceNumbers and file names are shuffled (unrelated to the positions); slices listed
    in ``skip`` are not written (missing slices).
    Stored pixels are ``round((value - intercept) / slope)`` as int16; a ``(s, r, c, 3)``
    uint8 volume is written as RGB. ``extra`` tags are set on every file.
    """
    folder.mkdir(parents=True, exist_ok=True)
    lps = world_to_lps(world_affine)
    step, colv, rowv, origin = lps[:3, 0], lps[:3, 1], lps[:3, 2], lps[:3, 3]
    ps = (float(np.linalg.norm(colv)), float(np.linalg.norm(rowv)))
    iop = [*(rowv / ps[1]), *(colv / ps[0])]
    n = volume.shape[0]
    rng = np.random.default_rng(shuffle_seed)
    numbers = rng.permutation(n) + 1
    names = rng.permutation(n)
    series_uid = uid or generate_uid()
    study_uid = generate_uid()
    paths = []
    for s in range(n):
        if s in skip:
            continue
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = sop_class
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        path = folder / f"img{names[s]:04d}"
        ds = FileDataset(str(path), {}, file_meta=meta, preamble=b"\0" * 128)
        ds.SOPClassUID = sop_class
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.StudyInstanceUID = study_uid
        ds.SeriesInstanceUID = series_uid
        ds.SeriesDescription = description
        ds.SeriesNumber = 7
        ds.Modality = modality
        ds.InstanceNumber = int(numbers[s])
        ds.ImagePositionPatient = [f"{v:.6f}" for v in origin + s * step]
        ds.ImageOrientationPatient = [f"{v:.8f}" for v in iop]
        ds.PixelSpacing = [f"{ps[0]:.6f}", f"{ps[1]:.6f}"]
        ds.SliceThickness = f"{np.linalg.norm(step):.6f}"
        ds.Rows, ds.Columns = volume.shape[1], volume.shape[2]
        for key, value in (extra or {}).items():
            setattr(ds, key, value)
        if volume.ndim == 4:  # RGB, 8 bits, pixel-interleaved
            ds.SamplesPerPixel = 3
            ds.PhotometricInterpretation = "RGB"
            ds.PlanarConfiguration = 0
            ds.BitsAllocated = ds.BitsStored = 8
            ds.HighBit = 7
            ds.PixelRepresentation = 0
            ds.PixelData = np.ascontiguousarray(volume[s], dtype=np.uint8).tobytes()
            pydicom.dcmwrite(str(path), ds, enforce_file_format=True)
            paths.append(path)
            continue
        ds.SamplesPerPixel = 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        ds.BitsAllocated = ds.BitsStored = 16
        ds.HighBit = 15
        ds.PixelRepresentation = 1
        ds.RescaleSlope = f"{slope:g}"
        ds.RescaleIntercept = f"{intercept:g}"
        raw = np.round((np.asarray(volume[s], float) - intercept) / slope)
        assert np.abs(raw).max() < 2**15, "values do not fit int16 with this slope/intercept"
        raw = raw.astype("<i2")
        ds.PixelData = raw.tobytes()
        pydicom.dcmwrite(str(path), ds, enforce_file_format=True)
        paths.append(path)
    return paths
