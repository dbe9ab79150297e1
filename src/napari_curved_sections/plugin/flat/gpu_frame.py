"""Drag frames on the GPU: the flat mesh drawn with the atlas as its texture.

A drag frame (focus drag, orientation change, coarse preview) re-flattens the mesh; the
volume samples do not change, only where each (u, v) lands on the flat canvas. So the
frame is drawn as a textured 2D mesh — flat ``xy`` vertices, the (u, v) atlas as the
texture, the vertices' (u, v) mapped into it as texture coordinates — and costs a vertex
upload and a repaint instead of a CPU rasterization of every pixel (the thesis did the
same in OpenGL). The exact raster image replaces it on release.

Why a vispy ``Mesh`` visual in the flat canvas's scene and not a napari ``Surface``
layer: napari 0.9's 2D Surface does show ``texture`` + ``texcoords``, but every
``data`` update rebuilds its ``TextureFilter`` texture (``_on_texture_change``), so each
frame re-uploads the whole atlas; measured on llvmpipe that is 1.6-1.9× the cost of
napari's own Image update, against about 1× for the mesh visual (issue 15).

The frame's :class:`~napari_curved_sections.FlatResult` carries an :class:`AtlasImage`:
its grid (``origin``, ``shape``, ``pixel_size``) is known at once, its pixels are
rasterized from the atlas only when something reads them (hover, a pick, the CPU
fallback), so picking and inspection keep answering during the drag.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ...flatview import FlatResult, FlatView
from ...sampling.atlas import texcoords_for
from ...sampling.raster import grid_for
from ...spec import FlattenSpec

__all__ = ["AtlasImage", "GpuFrame", "frame_result"]


class AtlasImage:
    """A drag frame's flat image, rasterized from the atlas on first access of its pixels.

    ``pixel_size``, ``origin`` and ``shape`` are the grid of
    :meth:`FlatView.preview_image <napari_curved_sections.FlatView.preview_image>`; any
    other attribute (``data``, ``mask``, ``face``, ``to_world`` …) is that image,
    computed once.
    """

    def __init__(self, view: FlatView, flat, spec: FlattenSpec):
        self.view = view
        self.flat = flat
        self.spec = spec
        self.atlas = view.atlas()
        self.pixel_size = float(view.preview_pixel_size(spec))
        self.origin, self.shape = grid_for(np.asarray(flat.xy, float), self.pixel_size)

    @cached_property
    def image(self):
        """The rasterized :class:`~napari_curved_sections.FlatImage`."""
        return self.view.preview_image(self.flat, self.spec)

    @property
    def rasterized(self) -> bool:
        """True once the pixels were computed."""
        return "image" in self.__dict__

    def __getattr__(self, name):
        if name.startswith("__") or name in ("image", "view", "flat", "spec", "atlas"):
            raise AttributeError(name)
        return getattr(self.image, name)


def frame_result(view: FlatView, spec: FlattenSpec) -> FlatResult:
    """A drag frame of ``view`` for ``spec``: ``view.render(preview=True)`` with the
    rasterization deferred (the GPU draws the frame from the mesh)."""
    view.spec = spec
    flat, plane = view.flatten(spec, coarse=True)
    image = AtlasImage(view, flat, spec)
    return FlatResult(flat=flat, image=image, spec=spec, preview=True, plane=plane)


class GpuFrame:
    """The textured flat mesh (and its distortion colouring) in a flat canvas's scene.

    Parameters
    ----------
    controller : FlatViewController
        Its ``flat_viewer``, ``layers`` (the image layer gives colormap and contrast)
        and ``anchor``.

    Attributes
    ----------
    mesh : vispy.scene.visuals.Mesh or None
        The textured mesh (None until the first frame).
    shading : vispy.scene.visuals.Mesh or None
        Per-face distortion colours (drawn when the distortion layer is shown).
    texture : ndarray (Hu, Hv, 4) uint8 or None
        The atlas through the image layer's colormap and contrast (before napari's
        vertical flip for OpenGL).
    texcoords : ndarray (V, 2) or None
        Texture coordinates of the frame's vertices (``texcoords_for`` of their (u, v)).
    distortion : bool
        Colour drag frames by the faces' distortion while the distortion layer is shown
        (default True; False hides the distortion during a drag, which saved ~10 ms of
        a ~90 ms frame on llvmpipe: ``D`` of the coarse mesh and a second mesh drawn).
    """

    def __init__(self, controller, *, distortion: bool = True):
        self.ctl = controller
        self.distortion = bool(distortion)
        self.mesh = None
        self.shading = None
        self.texture = None
        self.texcoords = None
        self._tex_key = None
        self._filter = None

    # ---- where to draw -------------------------------------------------------------
    def _canvas(self):
        """The VispyCanvas drawing the controller's flat viewer (None: no Qt canvas)."""
        return self.ctl.qt_canvas()

    @property
    def visible(self) -> bool:
        """True while the mesh stands in for the image layer."""
        return self.mesh is not None and self.mesh.visible

    # ---- drawing -------------------------------------------------------------------
    def draw(self, result: FlatResult, *, distortion: bool = False) -> bool:
        """Show ``result``'s flat mesh textured by the atlas; False if there is no canvas.

        ``distortion``: also colour the faces by their distortion ``D`` (and folded faces
        red), as the distortion and folded layers do.
        """
        canvas = self._canvas()
        image = result.image
        if canvas is None or not isinstance(image, AtlasImage):
            return False
        flat = result.flat
        vertices = self._vertices(flat)
        faces = np.asarray(flat.faces)
        if self.mesh is None:
            self._make(canvas)
        # the parallel flattening re-meshes with the focus: new faces and (u, v) each frame
        atlas = image.atlas
        self.texcoords = texcoords_for(np.asarray(flat.uv), atlas.u_range, atlas.v_range)
        if self._filter is None:
            from vispy.visuals.filters import TextureFilter

            self.mesh.set_data(vertices=vertices, faces=faces, color="white")
            self._filter = TextureFilter(np.zeros((1, 1, 4), np.uint8), self.texcoords)
            self.mesh.attach(self._filter)
        else:
            _replace_mesh(self.mesh, vertices, faces)
            self._filter.texcoords = self.texcoords  # indexed by the new faces
        self._update_texture(atlas)
        order = self._image_order(canvas)
        self.mesh.order = order + 0.25
        self.mesh.visible = True
        if distortion:
            colors = _distortion_colors(result)
            if not _replace_mesh(self.shading, vertices, faces, face_colors=colors):
                self.shading.set_data(vertices=vertices, faces=faces, face_colors=colors)
            self.shading.order = order + 0.5
            self.shading.visible = True
        else:
            self.shading.visible = False
        return True

    def hide(self) -> None:
        """Hide the mesh (the exact raster image is back)."""
        for node in (self.mesh, self.shading):
            if node is not None:
                node.visible = False

    def remove(self) -> None:
        """Take the visuals out of the scene."""
        for node in (self.mesh, self.shading):
            if node is not None:
                node.parent = None
        self.mesh = self.shading = self._filter = None
        self._tex_key = None

    # ---- internals -----------------------------------------------------------------
    def _make(self, canvas) -> None:
        from vispy.scene.visuals import Mesh

        self.mesh = Mesh(color="white")
        self.mesh.set_gl_state("translucent", depth_test=False, cull_face=False)
        self.shading = Mesh()
        self.shading.set_gl_state("additive", depth_test=False, cull_face=False)
        for node in (self.mesh, self.shading):
            node.visible = False
            node.parent = canvas.view.scene

    def _vertices(self, flat) -> np.ndarray:
        # vispy scene coordinates are (x, y) = flat canvas (col, row), display turn
        # included; z = 0
        canvas_xy = self.ctl.canvas_point(np.asarray(flat.xy, float))
        out = np.zeros((len(canvas_xy), 3), np.float32)
        out[:, 0], out[:, 1] = canvas_xy[:, 1], canvas_xy[:, 0]
        return out

    def _update_texture(self, atlas) -> None:
        layer = self.ctl.layers["image"]
        lo, hi = (float(c) for c in layer.contrast_limits)
        key = (id(atlas), layer.colormap.name, lo, hi, float(layer.gamma))
        if key == self._tex_key:
            return
        from vispy.gloo import Texture2D

        self.texture = atlas_rgba(atlas.atlas, layer.colormap, (lo, hi), layer.gamma)
        # OpenGL rows start at the bottom: flip as napari's Surface layer does
        self._filter.fshader["u_texture"] = Texture2D(
            np.flipud(self.texture), interpolation="linear"
        )
        self._tex_key = key

    def _image_order(self, canvas) -> float:
        visual = canvas.layer_to_visual.get(self.ctl.layers["image"])
        return float(visual.node.order) if visual is not None else 0.0


def _replace_mesh(mesh, vertices: np.ndarray, faces: np.ndarray, face_colors=None) -> bool:
    """Give a drawn mesh new vertices and faces (and per-face colours) in its buffers.

    ``Mesh.set_data`` re-links the visual's shader functions (colour transform, LUT) and
    so rebuilds the shader program on every frame (measured: once per drag frame, a few
    ms each on llvmpipe; issue 15). A drag frame changes only data, so only the buffers
    ``MeshVisual._update_data`` uploads are refilled (face-indexed positions, and the
    per-vertex colours when the mesh has them); the texture filter then re-indexes its
    coordinates by the new faces. False (nothing changed) when the mesh was not drawn
    with per-face colours but ``face_colors`` are given, or not set up yet.
    """
    md = mesh.mesh_data
    buf = getattr(mesh, "_vertices", None)
    if buf is None or md.get_faces() is None:
        return False
    colour_buf = None
    if face_colors is not None:
        if not md.has_face_color() or mesh._data_changed:  # not drawn once yet
            return False
        try:
            colour_buf = mesh.shared_program.vert["base_color"]
        except KeyError:
            return False
        if not hasattr(colour_buf, "set_data"):
            return False
    md.set_vertices(vertices)
    md.set_faces(np.asarray(faces, np.uint32))
    buf.set_data(vertices[faces].reshape(-1, 3), convert=True)
    if colour_buf is not None:
        md.set_face_colors(face_colors)
        colour_buf.set_data(np.repeat(np.asarray(face_colors, np.float32), 3, axis=0))
    mesh._bounds = md.get_bounds()
    mesh.update()
    return True


def atlas_rgba(atlas: np.ndarray, colormap, contrast_limits, gamma: float = 1.0) -> np.ndarray:
    """The atlas as RGBA uint8 through a napari colormap and contrast limits.

    Scalar atlases ``(Hu, Hv)`` go through ``colormap``; colour atlases ``(Hu, Hv, C)``
    are scaled per channel (alpha 1 where C = 3).
    """
    a = np.asarray(atlas, float)
    lo, hi = contrast_limits
    norm = np.clip((a - lo) / max(hi - lo, 1e-12), 0.0, 1.0) ** float(gamma)
    norm = np.nan_to_num(norm, nan=0.0)
    if a.ndim == 2:
        rgba = np.asarray(colormap.map(norm.ravel()), float).reshape(*a.shape, 4)
    else:
        rgba = np.ones((*a.shape[:2], 4))
        rgba[..., : min(a.shape[2], 4)] = norm[..., :4]
    return np.ascontiguousarray(np.round(rgba * 255), dtype=np.uint8)


def _distortion_colors(result: FlatResult) -> np.ndarray:
    """Per-face RGBA as the distortion (gray, 0.6, additive) and folded (red) layers."""
    d = result.distortion
    dmax = max(float(d.max), 1.0 + 1e-6)
    per_face = np.where(np.isfinite(d.per_face), d.per_face, dmax)
    g = np.clip((per_face - 1.0) / (dmax - 1.0), 0.0, 1.0)
    colors = np.empty((len(g), 4), np.float32)
    colors[:, :3] = g[:, None]
    colors[:, 3] = 0.6
    flipped = result.flat.flipped()
    colors[flipped] = (1.0, 0.0, 0.0, 1.0)
    return colors
