"""Run a document's flattening definition: surface → flat mesh → flat image.

The thin layer between a :class:`~.document.FlattenSpec` and the flatten / sampling API,
shared by the batch CLI and (later) the napari reader, so both flatten a document the same
way. World units and napari ``(z, y, x)`` order throughout.
"""

from __future__ import annotations

from ..flatten import flatten_bennis, flatten_parallel, flatten_radial, flatten_ruled
from ..geometry import RuledSurface
from ..sampling import extract_texture
from .document import FlattenSpec

__all__ = ["default_focus", "flatten_from_spec", "texture_from_spec"]


def default_focus(surface) -> tuple[float, float]:
    """Centre ``(u, v)`` of a surface's parameter rectangle (the default focus)."""
    (u0, u1), (v0, v1) = surface.u_range, surface.v_range
    return 0.5 * (u0 + u1), 0.5 * (v0 + v1)


def flatten_from_spec(surface, spec: FlattenSpec, *, focus=None):
    """Flatten ``surface`` as ``spec`` says.

    Parameters
    ----------
    surface : RuledSurface or CoonsSurface
        As built by :meth:`Document.build_surfaces`.
    spec : FlattenSpec
        ``method`` picks :func:`flatten_ruled` (``steps[0]`` is its ``t`` step),
        :func:`flatten_parallel` (``normal``, ``phi`` → ``angle``), :func:`flatten_radial`
        (``reference``, ``dtheta``) or :func:`flatten_bennis`.
    focus : (float, float), optional
        Overrides ``spec.focus``; default :func:`default_focus`.

    Returns
    -------
    FlatMesh

    Raises
    ------
    ValueError
        From the flattening (e.g. a plane tangent at the focus), or ``method="ruled"`` on a
        surface that is not ruled.
    """
    if not isinstance(spec, FlattenSpec):
        spec = FlattenSpec.model_validate(spec)
    steps = None if spec.steps is None else tuple(spec.steps)
    if spec.method == "ruled":
        if not isinstance(surface, RuledSurface):
            raise ValueError("method 'ruled' needs a ruled surface; use 'parallel' instead")
        return flatten_ruled(surface, step=None if steps is None else steps[0])
    f = focus if focus is not None else spec.focus
    f = default_focus(surface) if f is None else (float(f[0]), float(f[1]))
    if spec.method == "parallel":
        return flatten_parallel(surface, f, normal=spec.normal, angle=spec.phi or 0.0, steps=steps)
    if spec.method == "radial":
        kw = {} if spec.dtheta is None else {"dtheta": spec.dtheta}
        return flatten_radial(surface, f, reference=spec.reference, steps=steps, **kw)
    return flatten_bennis(surface, f, steps=steps)


def texture_from_spec(
    flat,
    volume,
    spec: FlattenSpec,
    *,
    scale=None,
    translate=None,
    affine=None,
    memory_budget=None,
    level=None,
    fill_value=0,
):
    """Sample the flat image of ``flat`` with the pixel size, interpolation and slab of ``spec``.

    Parameters
    ----------
    flat : FlatMesh
    volume : array or list of arrays
        numpy / dask / zarr volume ``(Z, Y, X[, C])`` or a pyramid (largest first).
    spec : FlattenSpec
        ``pixel_size`` (world units), ``order``, ``thickness``, ``slab``, ``offset``.
    scale, translate, affine
        The volume's napari world transform (level 0).
    memory_budget : int, optional
        Bytes, see :func:`extract_texture`.
    level : int, optional
        Pyramid level (default: chosen from the pixel size).
    fill_value : scalar
        Value of masked pixels.

    Returns
    -------
    FlatImage
    """
    if not isinstance(spec, FlattenSpec):
        spec = FlattenSpec.model_validate(spec)
    return extract_texture(
        flat,
        volume,
        pixel_size=spec.pixel_size,
        order=spec.order,
        scale=scale,
        translate=translate,
        affine=affine,
        fill_value=fill_value,
        thickness=spec.thickness,
        slab=spec.slab,
        offset=spec.offset,
        memory_budget=memory_budget,
        level=level,
    )
