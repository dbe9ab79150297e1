"""Surfaces given by a user function ``(u, v) -> (..., 3)`` (analytic surfaces, scripts)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._validation import check_finite
from .surface import Surface

# Five-point stencils; a point closer than 2 h to the range end uses the same five nodes
# shifted inward, so ``function`` is never called outside its range.
_OFFSETS = np.arange(-2, 3)


def _stencil_weights(shift: int) -> tuple[np.ndarray, np.ndarray]:
    """Weights of f'(0) and f''(0) from f at nodes ``_OFFSETS + shift`` (unit spacing)."""
    nodes = (_OFFSETS + shift).astype(float)
    vander = np.vander(nodes, 5, increasing=True).T  # row k: nodes**k
    w1 = np.linalg.solve(vander, np.array([0.0, 1.0, 0.0, 0.0, 0.0]))
    w2 = np.linalg.solve(vander, np.array([0.0, 0.0, 2.0, 0.0, 0.0]))
    return w1, w2


_W1, _W2 = (np.array(w) for w in zip(*(_stencil_weights(s) for s in range(-2, 3)), strict=True))


class ParametricSurface(Surface):
    """A surface defined by a vectorized function.

    Parameters
    ----------
    function : callable
        ``function(u, v)`` with broadcastable float arrays, returning world points
        ``(..., 3)`` in ``(z, y, x)`` order.
    u_range, v_range : (float, float)
        Parameter rectangle, ``lo < hi``.
    derivatives : callable, optional
        ``derivatives(u, v) -> (P_u, P_v, P_uu, P_uv, P_vv)``. Without it, derivatives
        are five-point finite differences with step ``2e-3`` of each range, shifted
        inward near the range ends so ``function`` is only called inside the range
        (for smooth functions of unit scale: errors about 1e-9 on first and 1e-7 on
        second derivatives inside, up to 1e-6 on second derivatives at the ends).

    Examples
    --------
    >>> sphere = ParametricSurface(
    ...     lambda u, v: np.stack(np.broadcast_arrays(
    ...         np.sin(v), np.cos(v) * np.sin(u), np.cos(v) * np.cos(u)), -1),
    ...     (-np.pi / 2, np.pi / 2), (-np.pi / 2, np.pi / 2))
    >>> float(abs(sphere.curvature(0.3, 0.2).gaussian).round(6))
    1.0
    """

    def __init__(
        self,
        function: Callable,
        u_range: tuple[float, float],
        v_range: tuple[float, float],
        *,
        derivatives: Callable | None = None,
    ):
        if not callable(function):
            raise ValueError("function must be callable as function(u, v) -> (..., 3)")
        self.u_range = _as_range(u_range, "u_range")
        self.v_range = _as_range(v_range, "v_range")
        self.function = function
        self._user_derivatives = derivatives
        probe = np.asarray(function(np.array(self.u_range[0]), np.array(self.v_range[0])))
        if probe.shape[-1:] != (3,):
            raise ValueError(
                f"function(u, v) must return points of shape (..., 3); got shape {probe.shape}"
            )

    def _call(self, u, v) -> np.ndarray:
        out = np.asarray(self.function(u, v), dtype=np.float64)
        shape = np.broadcast_shapes(np.shape(u), np.shape(v)) + (3,)
        if out.shape != shape:
            out = np.broadcast_to(out, shape)
        check_finite(out, "function(u, v)")
        return out

    def _evaluate(self, u, v, order):
        p = self._call(u, v)
        if order == 0:
            return [p]
        if self._user_derivatives is not None:
            shape = p.shape
            d = [
                np.broadcast_to(np.asarray(x, float), shape) for x in self._user_derivatives(u, v)
            ]
            return [p, *d] if order == 2 else [p, d[0], d[1]]
        return [p, *self._finite_differences(u, v, order)]

    def _finite_differences(self, u, v, order):
        u, v = np.broadcast_arrays(u, v)
        shape = u.shape
        u, v = u.ravel(), v.ravel()
        hu = 2e-3 * (self.u_range[1] - self.u_range[0])
        hv = 2e-3 * (self.v_range[1] - self.v_range[0])
        su, w1u, w2u = _shifts(u, self.u_range, hu)
        sv, w1v, w2v = _shifts(v, self.v_range, hv)
        nodes_u = u[None, :] + (_OFFSETS[:, None] + su[None, :]) * hu  # (5, N)
        nodes_v = v[None, :] + (_OFFSETS[:, None] + sv[None, :]) * hv
        nodes_u = np.clip(nodes_u, *self.u_range)
        nodes_v = np.clip(nodes_v, *self.v_range)
        # f on the 5 × 5 stencil grid around each point: (5, 5, N, 3)
        f = self._call(nodes_u[:, None, :], nodes_v[None, :, :])
        # the column through the point itself (v offset 0 means node index 2 - sv)
        col_v = (2 - sv)[None, None, :, None]
        col_u = (2 - su)[None, None, :, None]
        f_along_u = np.take_along_axis(f, np.broadcast_to(col_v, (5, 1, len(u), 1)), 1)[:, 0]
        f_along_v = np.take_along_axis(f, np.broadcast_to(col_u, (1, 5, len(u), 1)), 0)[0]
        pu = np.einsum("kn,kni->ni", w1u, f_along_u) / hu
        pv = np.einsum("kn,kni->ni", w1v, f_along_v) / hv
        out = [pu, pv]
        if order == 2:
            puu = np.einsum("kn,kni->ni", w2u, f_along_u) / hu**2
            pvv = np.einsum("kn,kni->ni", w2v, f_along_v) / hv**2
            puv = np.einsum("kn,ln,klni->ni", w1u, w1v, f) / (hu * hv)
            out += [puu, puv, pvv]
        return [x.reshape(shape + (3,)) for x in out]


def _shifts(x, span, h):
    """Integer stencil shift per point (so nodes stay in ``span``) and its weights (5, N)."""
    lo, hi = span
    shift = np.zeros(x.shape, dtype=np.int64)
    shift = np.where(x - 2 * h < lo, np.ceil((lo - (x - 2 * h)) / h - 1e-9), shift)
    shift = np.where(x + 2 * h > hi, -np.ceil((x + 2 * h - hi) / h - 1e-9), shift)
    shift = np.clip(shift, -2, 2).astype(np.int64)
    return shift, _W1[shift + 2].T, _W2[shift + 2].T


def _as_range(r, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in r)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi) of numbers, got {r!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"{name} must be finite with lo < hi, got {r!r}")
    return lo, hi
