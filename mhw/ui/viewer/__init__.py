"""The interactive pyvista viewer: ``mhw.view(mesh)`` and ``mhw view FILE``.

What a person can do, on the desktop:

- drag the **t slider** (bottom; log scale over the scales where the fields change, the paper's
  t = 10 … 640 cut at Sun et al.'s 4 ln 10 / λ_2, beyond which every field is flat; its title shows t);
- press **k** to cycle the kernel (heat, Mexican hat, biharmonic) and **m** to
  cycle what is shown (the kernel at the centre vertex, the CWT magnitude of
  the coordinates, the mean curvature, the keypoints);
- **click** on the surface (press and release without moving) or press **p**
  with the mouse over it to move the kernel's centre there; dragging rotates;
- press **u** to turn which axis is up and **f** to turn which side faces you (the hint at the
  bottom says so); **q** closes it.

In keypoints mode the slider keeps the keypoints found at scale t and coarser, t taken down to the
nearest scale searched (all of them at its left end, or when none is that coarse), each drawn as
``mhw features --screenshot`` draws it (:mod:`mhw.ui.balls`), and a click or **p** names the
keypoint nearest the point. They are :func:`mhw.detect_features`' with its defaults: those of
``mhw features``, over scales the slider covers.

**Keeping up.** What depends on neither t nor the centre is computed once: the eigenvectors in
memory, the coordinates' coefficients Φᵀ M v, the normals, the actors. A change of t, kernel,
mode or centre then costs one matrix–vector product with Φ, an in-place update of the scalars and
one render (``benchmarks/bench_viewer.py`` times each). That fast view is the spectral
(truncated) field; where the pairs leave out more than the accuracy asks (small t), the
viewer says so on screen ("refining when the hand stops") and, once nothing has moved for
:data:`mhw.ui.viewer.refine.REFINE_SECONDS`, shows the library's result (:func:`mhw.apply_kernel`'s
``"hybrid"`` route: the pairs and the rest eigen-free, with its proven bound; never a new solve for
more pairs). The refinement holds the window while it runs: a drag that resumes then waits for it.
The keypoints are found at the first switch to that mode. Whether the pairs are enough is an
on-screen status in the viewer's words, not a warning in the terminal.

Without a display it says so and exits 2 (use ``--screenshot``, or ``xvfb-run``). A spectrum is
passed as a keyword (``mhw.view(mesh, spectrum=s)``). A mesh of more than
:data:`mhw.ui.viewer.scene.DISPLAY_FACES` faces is drawn decimated (VTK's quadric decimation);
every value and every pick stays on the full mesh (``benchmarks/bench_large.py``).

In Jupyter (``pip install "mhw[notebook]"``: JupyterLab, ipywidgets and pyvista's trame backend,
``pyvista[jupyter]``) the same state is driven by ipywidgets above pyvista's trame widget: a t
slider, the kernel and what is shown as buttons (they take the place of the desktop keys, which the
browser keeps for itself), the centre vertex as a number, and a click on the surface moves the
centre; the 3D view rotates on drag in the browser. A status line says what is being computed.
The state is on the returned object (``v = mhw.view(mesh)``; ``v.kernel``, ``v.t``, ``v.center``);
as a cell's last line it shows the widget only. Every :mod:`mhw.ui.plot` figure's
``.show()`` is an interactive widget there too; executed without a browser
(``PYVISTA_JUPYTER_BACKEND=static jupyter nbconvert --execute``) the same figures are pictures.
trame-pyvista also brings trame-vtklocal, which downloads VTK's WebAssembly build in every session
for a "wasm" mode mhw does not use (offline, a traceback in the notebook): importing mhw points
``VTK_WASM_DIR_OVERRIDE`` at an empty folder so that nothing is fetched; set it yourself to use
that mode. The camera is :func:`mhw.ui.plot.orient`'s (``up``, ``front``; None: its default view).

Every change of state is logged once on the ``mhw.ui.viewer`` logger (``mhw -v view`` prints it),
so a test that drives the real window can read what happened; the stages of the start-up (the
spectrum, the scene) go to the ``mhw.progress`` log, which the command line shows.

Holds ``state`` (:class:`Viewer`: the state, its callbacks, and :func:`view`), ``fields`` (what is
shown for a mode, kernel, t and centre: fast from the pairs, refined by the library), ``scene`` (the
actors, made once and updated in place, and the camera), ``keypoints`` (the keypoints mode),
``refine`` (refining when the hand stops), ``controls`` (the slider, keys, buttons and picking),
``jupyter`` (the ipywidgets controls and the notebook's timer) and ``base`` (the attributes and
methods the mixins share, declared once for the type checker).
"""

from mhw.ui.viewer.controls import AXES
from mhw.ui.viewer.fields import KERNELS, MODES
from mhw.ui.viewer.state import DEFAULT_K, Viewer, view

__all__ = ["Viewer", "view", "KERNELS", "MODES", "AXES", "DEFAULT_K"]
