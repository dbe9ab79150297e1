"""The narrowest section of a lumen profile and its diameter reduction (NASCET-style, methods
§9.2).

The rule, on the sections of a :func:`lumen_profile` where the lumen was found:

1. The narrowest section: the smallest minimum caliper diameter ``d_min`` at ``s``.
2. The narrowed segment: the run of sections around it whose ``d_min`` is below 90 % of
   the profile's median ``d_min``.
3. The reference diameter ``reference_d``: the median ``d_min`` of the sections within
   ``window`` beyond each end of the narrowed segment (both sides where the vessel goes
   on; one side at a vessel end) — the healthy lumen beside the narrowing.
4. ``percent = 100 · (1 − d_min / reference_d)``, at least 0.

NASCET measures the narrowest diameter against the normal diameter of the vessel beyond
the narrowing on an angiogram; the minimum caliper diameter of each section is its 3D
counterpart (the projection's width seen from the least favourable side).
"""

from __future__ import annotations

import numpy as np

from .._validation import as_positive

_NARROW = 0.9


def stenosis(profile, *, window=10.0) -> dict:
    """The narrowest section of a lumen profile and its percent diameter reduction.

    Parameters
    ----------
    profile : dict
        A :func:`lumen_profile` result (needs ``s`` and ``d_min``; ``found`` and
        ``clipped`` are honoured: sections without lumen, or cut by the section edge,
        are left out).
    window : float
        Length of healthy vessel, world units, taken on each side of the narrowing for
        the reference diameter.

    Returns
    -------
    dict
        ``s`` (arc length of the narrowest section), ``d_min`` (its diameter),
        ``reference_d``, ``percent`` (diameter reduction, %), and ``start``, ``end``
        (arc lengths of the narrowed segment).

    Raises
    ------
    ValueError
        A profile without ``s``/``d_min``, fewer than 3 measured sections, or no
        healthy lumen within ``window`` of the narrowing.

    Examples
    --------
    >>> import numpy as np
    >>> s = np.arange(0.0, 40.0, 1.0)
    >>> d = np.where(np.abs(s - 20) <= 2, 3.0, 6.0)
    >>> r = stenosis({"s": s, "d_min": d}, window=5.0)
    >>> r["s"], r["reference_d"], round(r["percent"], 1)
    (18.0, 6.0, 50.0)
    """
    window = as_positive(window, "window")
    try:
        s = np.asarray(profile["s"], dtype=np.float64)
        d = np.asarray(profile["d_min"], dtype=np.float64)
    except (KeyError, TypeError, IndexError):
        raise ValueError(
            "profile must be a lumen_profile result with 's' and 'd_min' arrays"
        ) from None
    if s.shape != d.shape or s.ndim != 1:
        raise ValueError(
            f"profile's 's' and 'd_min' must be 1D arrays of one length, got {s.shape} and "
            f"{d.shape}"
        )
    ok = np.isfinite(s) & np.isfinite(d) & (d > 0)
    for key in ("found",):
        if key in profile:
            ok &= np.asarray(profile[key], bool)
    if "clipped" in profile:
        ok &= ~np.asarray(profile["clipped"], bool)
    idx = np.flatnonzero(ok)
    if len(idx) < 3:
        raise ValueError(
            f"the profile has {len(idx)} measured section(s); a stenosis needs at least 3 "
            "(use a smaller step or a longer curve)"
        )
    order = idx[np.argsort(s[idx], kind="stable")]
    ss, dd = s[order], d[order]
    k = int(np.argmin(dd))
    narrow = dd < _NARROW * float(np.median(dd))
    lo = hi = k
    while lo > 0 and narrow[lo - 1]:
        lo -= 1
    while hi < len(dd) - 1 and narrow[hi + 1]:
        hi += 1
    beside = ((ss < ss[lo]) & (ss >= ss[lo] - window)) | ((ss > ss[hi]) & (ss <= ss[hi] + window))
    beside &= ~narrow
    if not beside.any():
        raise ValueError(
            f"no healthy lumen within window={window:g} of the narrowing (s {ss[lo]:.4g} to "
            f"{ss[hi]:.4g}); pass a larger window or measure a longer stretch of the vessel"
        )
    ref = float(np.median(dd[beside]))
    return {
        "s": float(ss[k]),
        "d_min": float(dd[k]),
        "reference_d": ref,
        "percent": max(0.0, 100.0 * (1.0 - float(dd[k]) / ref)),
        "start": float(ss[lo]),
        "end": float(ss[hi]),
    }
