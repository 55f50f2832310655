"""What every part of the :class:`mhw.ui.viewer.Viewer` holds: its attributes and the methods the
mixins call across each other, declared once for the type checker.

Each mixin (:mod:`~mhw.ui.viewer.fields`, :mod:`~mhw.ui.viewer.scene`, ...) derives from
:class:`ViewerBase`, so that a mixin's ``self.render()`` or ``self.mesh`` is checked against the one
place that says what it is. The methods are declared under ``TYPE_CHECKING`` only: at run time each
comes from the mixin that defines it, and this class adds nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    import pyvista as pv
    from scipy.spatial import cKDTree
    from vtkmodules.vtkInteractionWidgets import vtkSliderWidget
    from vtkmodules.vtkRenderingAnnotation import vtkScalarBarActor

    from mhw.apps.features import Features
    from mhw.mesh.mesh import Mesh
    from mhw.spectral.harmonics import Spectrum
    from mhw.ui.viewer.fields import SpectralFields

#: What a field depends on: (mode, kernel, t, centre; the centre None where the mode ignores it).
State = tuple[str, str, float, int | None]
#: A field (n,) as the viewer shows it.
Field = npt.NDArray[np.float64]


class ViewerBase:
    """The viewer's attributes (set by :class:`mhw.ui.viewer.Viewer` and its mixins) and the
    methods one mixin calls on another."""

    # the state (mhw.ui.viewer.state)
    mesh: Mesh
    spectrum: Spectrum
    accuracy: float
    up: str | npt.ArrayLike | None
    front: str | npt.ArrayLike | None
    t: float
    kernel: str
    mode: str
    center: int
    vertex_numbers: npt.NDArray[np.int64] | None
    features: Features | None
    refine_delay: float | None
    display_faces: int
    title: str
    status: str
    values: Field
    pending: bool
    _listeners: list[Callable[[], None]]
    _logged: str | None
    _logged_status: str
    # the fields (mhw.ui.viewer.fields)
    _fast: SpectralFields | None
    _refined_state: tuple[State, Field, bool] | None
    _short: bool
    # the scene (mhw.ui.viewer.scene)
    plotter: pv.Plotter
    _poly: pv.PolyData
    _shown: npt.NDArray[np.int64] | None
    _surface: pv.Actor
    _scalar_bar: vtkScalarBarActor
    _title: pv.Text
    _status: pv.Text
    _ball_shape: pv.PolyData
    _ball_base: npt.NDArray[np.float64]
    _ball: pv.Actor
    _cmap: str
    _saliency: npt.NDArray[np.float64] | None
    # the keypoints (mhw.ui.viewer.keypoints)
    _features_poly: pv.PolyData | None
    _features_actor: pv.Actor | None
    _glyphs_of: dict[float, pv.PolyData | None]
    _shown_level: float
    _shown_features: int
    _named: int | None
    # the refinement (mhw.ui.viewer.refine)
    _refine_at: float | None
    _scheduler: Callable[[float], None]
    # the controls (mhw.ui.viewer.controls)
    _slider: vtkSliderWidget | None
    _help: pv.Text | None
    _kdtree: cKDTree
    _press_at: tuple[int, int] | None
    # the Jupyter side (mhw.ui.viewer.jupyter)
    _ticking: bool
    _shown_in: int | None

    if TYPE_CHECKING:
        # state
        @property
        def t_range(self) -> tuple[float, float]: ...
        def vertex_number(self, vertex: int) -> int: ...
        def set_t(self, t: float) -> None: ...
        def set_log_t(self, log10_t: float) -> None: ...
        def set_kernel(self, name: str) -> None: ...
        def set_mode(self, name: str) -> None: ...
        def cycle_kernel(self) -> None: ...
        def cycle_mode(self) -> None: ...
        # fields
        def _state(self) -> State: ...
        def _title_of(self) -> str: ...
        def _library_field(self, state: State) -> tuple[Field, bool]: ...
        def _values(self, state: State) -> tuple[Field, bool]: ...
        def _status_text(self, final: bool) -> str: ...
        # scene
        def render(self) -> None: ...
        def _orient(self, up: str | npt.ArrayLike | None, front: str | npt.ArrayLike | None,
                    center: int | None) -> None: ...
        # keypoints
        def _show_features(self, visible: bool) -> None: ...
        def _keypoints_title(self) -> str: ...
        # refine
        def _schedule_refine(self) -> None: ...
        def refine(self) -> None: ...
        def _tick(self) -> bool: ...
        # controls
        def pick(self, point_or_vertex: int | npt.ArrayLike) -> None: ...
        def _observe_clicks(self) -> None: ...
