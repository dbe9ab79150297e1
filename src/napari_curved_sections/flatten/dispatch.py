"""The one flattening dispatcher: :func:`flatten` runs a :class:`~..spec.FlattenSpec`.

The per-method functions (:func:`flatten_parallel`, :func:`flatten_radial`,
:func:`flatten_ruled`, :func:`flatten_bennis`) stay the building blocks; this maps the
spec's fields onto their keywords, so the flat view, the batch CLI and the document all
flatten the same way.
"""

from __future__ import annotations

from ..geometry import RuledSurface
from ..geometry.mesh_surface import MeshSurface
from .bennis import flatten_bennis
from .flatmesh import FlatMesh
from .focus import default_focus
from .optimal import OptimalPlane, optimal_plane
from .parallel import flatten_parallel
from .radial import flatten_radial
from .ruled import flatten_ruled
from .samples import SurfaceSamples, as_samples

__all__ = ["flatten"]


def flatten(surface, spec, *, plane: OptimalPlane | None = None) -> FlatMesh:
    """Flatten ``surface`` as ``spec`` says.

    Parameters
    ----------
    surface : Surface or SurfaceSamples
        Ruled, Coons or parametric surface; :class:`SurfaceSamples` reuse their cached
        grid (then ``spec.steps`` must be None or equal to theirs).
    spec : FlattenSpec or dict
        ``method`` picks the flattening; ``focus``/``roi`` (see :func:`default_focus`),
        ``normal``/``phi`` (parallel), ``reference``/``dtheta`` (radial) and ``steps``
        are passed on.
    plane : OptimalPlane, optional
        A precomputed optimal plane for parallel planes without ``normal`` (the flat
        view caches one per ROI); default computed here.

    Returns
    -------
    FlatMesh

    Raises
    ------
    ValueError
        An invalid spec (naming the field), ``method="ruled"`` on a surface that is not
        ruled, or what the flattening itself refuses (e.g. a plane tangent at the focus);
        a flattening without a single face.

    Examples
    --------
    >>> import numpy as np
    >>> from napari_curved_sections import CoonsSurface, FlattenSpec, flatten
    >>> rows = [np.array([[z, 3 * np.sin(x / 9), x] for x in np.linspace(0, 40, 5)])
    ...         for z in (0.0, 10.0, 20.0)]
    >>> flat = flatten(CoonsSurface(rows), FlattenSpec(method="radial", dtheta=5.0))
    >>> flat.method
    'radial'
    """
    flat = _flatten(surface, spec, plane)
    if not len(flat.faces):  # e.g. crossing Coons curves: no face would be drawn or measured
        raise ValueError(
            f"the {flat.method or 'flat'} flattening has no faces: the surface folds or "
            "collapses everywhere (e.g. crossing Coons curves); check the curves"
        )
    return flat


def _flatten(surface, spec, plane) -> FlatMesh:
    from ..spec import FlattenSpec

    spec = FlattenSpec.validated(spec)
    steps = None if spec.steps is None else tuple(spec.steps)
    surf = surface.surface if isinstance(surface, SurfaceSamples) else surface
    if isinstance(surf, MeshSurface):  # plane sections of the mesh (methods §10.2)
        return _flatten_mesh(surf, spec, steps, plane)
    if spec.method == "ruled":
        if not isinstance(surf, RuledSurface):
            raise ValueError("method 'ruled' needs a ruled surface; use 'parallel' instead")
        return flatten_ruled(surf, step=None if steps is None else steps[0])
    focus = default_focus(surf, spec.focus, spec.roi)
    if spec.method == "radial":  # traces the surface itself (its own cache per steps)
        return flatten_radial(
            surf, focus, dtheta=spec.dtheta_value, reference=spec.reference, steps=steps
        )
    samples = as_samples(surface, steps)  # one sampling for the plane and the flattening
    if spec.method == "bennis":
        return flatten_bennis(samples, focus)
    if spec.normal is not None:
        normal = spec.normal
    else:
        # the plane belongs to the surface (and ROI), not to the focus: measured at the
        # default focus, so a drag reuses one cached plane (the flat view's cache)
        normal = plane
        if normal is None:
            normal = optimal_plane(samples, roi=spec.roi, objective=spec.objective_value)
    return flatten_parallel(samples, focus, normal=normal, angle=spec.phi_value)


def _flatten_mesh(mesh: MeshSurface, spec, steps, plane=None) -> FlatMesh:
    """:func:`flatten` for a mesh: ``focus``/``roi`` are in the mesh's ``(u, v)`` (Tutte)
    parameters (as on its flat meshes); no focus and no ROI: the area centroid."""
    from ..geometry.polygons import polygon_centroid
    from .mesh import flatten_mesh_parallel, flatten_mesh_radial

    if spec.method not in ("parallel", "radial"):
        raise ValueError(
            f"method {spec.method!r} needs a parametric surface; a mesh flattens by "
            "'parallel' or 'radial'"
        )
    focus = None
    if spec.roi is not None:
        focus = polygon_centroid(spec.roi)
    elif spec.focus is not None:
        focus = tuple(spec.focus)
    if spec.method == "radial":
        return flatten_mesh_radial(
            mesh, focus, dtheta=spec.dtheta_value, reference=spec.reference, steps=steps
        )
    normal = spec.normal if spec.normal is not None else plane  # None: computed there
    return flatten_mesh_parallel(mesh, focus, normal=normal, angle=spec.phi_value, steps=steps)
