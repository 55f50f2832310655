"""The viewer's scene: the surface as drawn, its colour bar, the title and status, the centre ball.

Every actor is made once (:meth:`SceneMixin._build_scene`) and every change of state updates them
in place (:meth:`SceneMixin.render`): VTK widgets such as the slider keep pointers into the
renderer, so actors are never removed under them (that crashes VTK).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw.mesh.mesh import Mesh
from mhw.ui.camera import default_centre, default_view, orient
from mhw.ui.plot import (
    DIVERGING,
    SEQUENTIAL,
    add_title,
    label_colour_bar,
    screenshot,
    symmetric_range,
    use_font,
    vtk_text,
)
from mhw.ui.saliency import vertex_saliency
from mhw.ui.viewer.base import ViewerBase

if TYPE_CHECKING:
    import os

    import pyvista as pv

log = logging.getLogger("mhw.ui.viewer")

#: How much of the window the shape fills (the colour bar takes the right edge).
FILL = 0.72
#: The most faces the viewer draws; a larger mesh is shown decimated (see :class:`mhw.ui.viewer.Viewer`).
DISPLAY_FACES = 400_000


def display_surface(mesh: Mesh,
                    max_faces: int = DISPLAY_FACES) -> tuple[pv.PolyData, npt.NDArray[np.int64] | None]:
    """``(polydata, shown)``: the mesh as drawn, and for each drawn vertex the index of the
    full mesh's vertex whose value it shows (None when every vertex is drawn once, in order).

    Above ``max_faces`` faces the mesh is drawn decimated (each drawn vertex shows its nearest
    full vertex). A surface gets its point normals here, once, split at sharp edges (30°) as
    pyvista's ``smooth_shading`` would; pyvista does that in a filter that runs again at every
    change of the scalars."""
    poly = mesh.to_pyvista()
    shown = None
    if mesh.dim == 2 and mesh.n_faces > max_faces:
        from scipy.spatial import cKDTree

        poly = poly.decimate(1.0 - max_faces / mesh.n_faces)
        log.info("viewer: %d faces drawn decimated to %d", mesh.n_faces, poly.n_cells)
        nearest = cKDTree(mesh.vertices).query(np.asarray(poly.points, dtype=np.float64))[1]
        shown = np.asarray(nearest, dtype=np.int64)
    if mesh.dim != 2:
        return poly, shown
    poly.point_data["drawn_from"] = np.arange(poly.n_points)
    poly = poly.compute_normals(split_vertices=True, feature_angle=30.0, cell_normals=False,
                                auto_orient_normals=False)
    drawn_from = np.asarray(poly.point_data.pop("drawn_from"), dtype=np.int64)
    if shown is None and np.array_equal(drawn_from, np.arange(mesh.n_vertices)):
        return poly, None
    return poly, drawn_from if shown is None else shown[drawn_from]


class SceneMixin(ViewerBase):
    """The :class:`mhw.ui.viewer.Viewer`'s actors, the camera, and the redraw of its state."""

    def _build_scene(self, center: int | None) -> None:
        """Every actor, once: the surface, its scalar bar, the title, the status, the centre ball;
        the centre is ``center``, or when None the most salient vertex the first view sees facing it."""
        import pyvista as pv

        p = self.plotter
        # software OpenGL (Xvfb, remote desktops) spends most of a frame on 4x multi-sampling;
        # FXAA is SSAA in VTK's EGL build, dearer still
        window = p.render_window
        if window is not None:  # a plotter just made has its window
            window.SetMultiSamples(0)
        self._poly, self._shown = display_surface(self.mesh, self.display_faces)
        self._poly.point_data["values"] = np.zeros(self._poly.n_points)
        self._surface = p.add_mesh(
            self._poly, scalars="values", cmap=DIVERGING, clim=(-1.0, 1.0), name="surface",
            smooth_shading=False, show_scalar_bar=True,
            scalar_bar_args={"title": "", "color": "black", "vertical": True,
                             "position_x": 0.84, "position_y": 0.2, "height": 0.6, "width": 0.06})
        if self.mesh.dim == 2:  # the normals are in the data (display_surface): no filter runs per frame
            self._surface.prop.interpolation = "gouraud"
        self._scalar_bar = next(iter(p.scalar_bars.values()))
        use_font(self._scalar_bar.GetTitleTextProperty(), self._scalar_bar.GetLabelTextProperty())
        self._title = add_title(p, "", position=(0.01, 0.95), viewport=True, font_size=11)
        self._status = add_title(p, "", position=(0.01, 0.91), viewport=True, font_size=9, name="status")
        diag = float(np.linalg.norm(np.ptp(self.mesh.vertices, axis=0)))
        self._ball_shape = pv.Sphere(radius=0.015 * diag, center=(0.0, 0.0, 0.0))
        self._ball_base = np.array(self._ball_shape.points)
        self._ball = p.add_mesh(self._ball_shape, color="black", name="center", pickable=False)
        self._features_poly = self._features_actor = None
        self._orient(self.up, self.front, center)
        if center is None:  # the most salient vertex this first view sees facing it
            cam = p.camera
            toward = np.asarray(cam.position, dtype=np.float64) - np.asarray(cam.focal_point, dtype=np.float64)
            center = default_centre(self.mesh, toward, np.asarray(cam.up, dtype=np.float64),
                                    saliency=self.saliency)
        self.center = center

    def render(self) -> None:
        """Update the scene in place for the current state and redraw it, once.

        Only the kernel mode depends on the centre: in the others a click that moves the
        centre reuses the field. The state line is logged when it changes."""
        keypoints = self.mode == "keypoints"
        state = self._state()
        if keypoints:
            values, final = np.zeros(self.mesh.n_vertices), True
        else:
            values, final = self._values(state)
        self.values, self.pending = values, not final
        self._show_features(keypoints)
        title = self._keypoints_title() if keypoints else self._title_of()
        mapper = self._surface.mapper
        mapper.scalar_visibility = not keypoints
        self._scalar_bar.SetVisibility(not keypoints)
        if not keypoints:
            # in place; pyvista_ndarray's __setitem__ marks the array and the surface modified.
            # pyvista's hint for that key says int or int array, yet it is numpy's (a slice works)
            self._poly.point_data["values"][:] = values if self._shown is None else values[self._shown]  # type: ignore[index]
            signed = bool(values.min() < 0 < values.max())
            if signed:
                clim = symmetric_range(values)
            else:
                lo, hi = float(values.min()), float(values.max())
                clim = (lo, hi if hi > lo else lo + 1.0)
            cmap = DIVERGING if signed else SEQUENTIAL
            if cmap != getattr(self, "_cmap", None):  # rebuilding the table costs a frame's upload
                mapper.lookup_table.cmap, self._cmap = cmap, cmap
            mapper.scalar_range = clim
            label_colour_bar(self._scalar_bar, clim, values, title="")
        ball_at = self.center if not keypoints else getattr(self, "_named", None)
        self._ball.SetVisibility(ball_at is not None and self.mode in ("kernel", "keypoints"))
        self._ball_shape.points[:] = self._ball_base + self.mesh.vertices[ball_at or 0]  # type: ignore[index]  # as above
        self._ball_shape.Modified()
        self.title, self.status = title, self._status_text(final)
        self._title.input = vtk_text(title)
        self._status.input = vtk_text(self.status)
        if self._slider is not None:
            self._slider.GetSliderRepresentation().SetTitleText(f"t = {self.t:.3g}")
        self.plotter.render()
        self._log_state()
        if self.pending:
            self._schedule_refine()
        for listener in self._listeners:
            listener()

    def _log_state(self) -> None:
        line = (f"viewer: kernel={self.kernel} mode={self.mode} center={self.vertex_number(self.center)} "
                f"t={self.t:.6g}")
        if line != self._logged:
            log.info("%s", line)
            self._logged = line
        if self.status != getattr(self, "_logged_status", None):
            log.info("viewer: status: %s", self.status or "-")
            self._logged_status = self.status

    @property
    def saliency(self) -> npt.NDArray[np.float64]:
        """The mesh's saliency (n,) that chooses the first view and centre
        (:func:`mhw.ui.saliency.vertex_saliency`), computed once."""
        saliency = getattr(self, "_saliency", None)
        if saliency is None:
            saliency = self._saliency = vertex_saliency(self.mesh)
        return saliency

    def _orient(self, up: str | npt.ArrayLike | None, front: str | npt.ArrayLike | None,
                center: int | None) -> None:
        """orient's view, the shape moved left of the colour bar (VTK's window centre); without
        ``front``, :func:`mhw.ui.camera.default_view` chooses it for ``center`` (None: its own)."""
        view = None if front is not None else default_view(self.mesh, up, centre=center,
                                                            saliency=self.saliency)
        orient(self.plotter, self.mesh, up=up, front=front, view=view, fill=FILL)
        self.plotter.camera.SetWindowCenter(0.16, 0.0)

    def screenshot(self, path: str | os.PathLike, *, overwrite: bool = False) -> str:
        """The picture, refined first, saved to ``path`` (PNG) atomically; an existing file only with
        ``overwrite=True``."""
        self.refine()
        return screenshot(self.plotter, path, overwrite=overwrite)
