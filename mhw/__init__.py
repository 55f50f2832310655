"""mhw: Mexican hat wavelets on manifolds (Hou & Qin, 2012).

The names a first session uses are here; the rest is in the subpackage that holds it:

- :mod:`mhw.mesh`: meshes, files, repair, generated shapes and sample data;
- :mod:`mhw.spectral`: the Laplace–Beltrami operator and its eigenpairs, one :class:`Spectrum`
  (with the spectral cache and the eigen-solvers);
- :mod:`mhw.wavelets`: the kernels of Table 1, the one way they are applied (with a proven
  bound), the continuous and discrete transforms (Eqs. 19–25);
- :mod:`mhw.apps`: curvature, keypoints, signatures, processing, correspondence, pipelines;
- :mod:`mhw.ui`: figures, the viewer, the command line;
- :mod:`mhw.batch`: collections of meshes on Dask.

Each subpackage imports only those above it in this list (the top level imports them all).

The paper, piece by piece:

- Eq. 3 and Section 6.1 (units of mean vertex area): ``laplace_beltrami``, ``spectrum(mesh, k)``;
  Eq. 4: ``Spectrum.forward(f)`` = Φᵀ M f and ``Spectrum.inverse``.
- Table 1, Eqs. 10–12: ``heat``, ``mexican_hat(t, order)``, ``biharmonic``, ``wave_kernel``
  (more in :mod:`mhw.wavelets.kernels`; compose with ``*``, ``+``, ``-``).
- Eq. 6, Figs. 1–4: ``kernel_rows``, ``kernel_diagonal``; Eq. 5, Theorem 1, Fig. 6:
  ``apply_kernel``. Every function with ``accuracy=`` returns its proven bound one way: as
  ``bound`` on the result it returns (``KernelResult``: ``.values`` and ``.bound``; the CWT's,
  the DWT's and the features' results).
- Theorem 5, Fig. 5 (truncation): ``mhw.wavelets.required_k``, ``truncation_bound`` and
  ``truncation_curve`` in :mod:`mhw.wavelets.transforms`; every result carries a proven bound.
- Theorems 6–7, Eqs. 19–25: ``cwt``, ``icwt`` (quadrature in ln t), ``dwt``, ``idwt(result, gains)``
  (lossless to round-off); ``cwt_scales``, ``icwt_error``, ``geometric_scales`` in
  :mod:`mhw.wavelets.transforms`.
- Section 6.2, Figs. 7–8: ``mean_curvature(spectrum, mesh, t)``, ``detect_features``
  (``mhw.apps.features.repeatability``, SHREC'10/'11).
- Section 6.3, Figs. 9–11, Eqs. 26–27: :mod:`mhw.apps.processing`; the pipeline ``filter_shape``.
- Fig. 4, Theorem 4, signatures: ``mhw_signature``, ``heat_kernel_signature``, and the descriptors
  of Sun et al., Bronstein–Kokkinos and Aubry et al. in :mod:`mhw.apps.signatures`; on deformed
  poses (Kim et al.'s protocol) :mod:`mhw.apps.poses` and :mod:`mhw.apps.correspondence`.
- Small t without (enough) eigenpairs, Hammond et al. [10]: ``apply_kernel(mhw.spectrum(mesh, 0),
  f, kernel)`` (eigen-free Chebyshev) or ``method="hybrid"``; ``method="auto"``, the default
  everywhere, chooses per scale.

The notebooks in notebooks/ reproduce Figs. 1–11 and Table 2 on our data.
"""

import logging as _logging

# the subpackages, reached as mhw.<name> (not in __all__: ``from mhw import *`` gives the names below)
from mhw import apps as apps
from mhw import batch as batch
from mhw import errors as errors
from mhw import mesh as mesh
from mhw import spectral as spectral
from mhw import ui as ui
from mhw import wavelets as wavelets
from mhw._version import __version__
from mhw.apps.curvature import mean_curvature
from mhw.apps.features import detect_features
from mhw.apps.pipeline import analyze, decompose, filter_shape, keypoints
from mhw.apps.signatures import heat_kernel_signature, mhw_signature
from mhw.errors import InputError, MhwError, MhwWarning
from mhw.mesh import data, shapes
from mhw.mesh.io import load_mesh, save_mesh
from mhw.mesh.mesh import Mesh
from mhw.mesh.repair import clean_mesh, diagnose
from mhw.spectral.harmonics import Spectrum, spectrum
from mhw.spectral.operator import laplace_beltrami
from mhw.ui import plot
from mhw.ui.viewer import view
from mhw.wavelets.apply import KernelResult, apply_kernel
from mhw.wavelets.diagonal import kernel_diagonal
from mhw.wavelets.kernels import Kernel, biharmonic, heat, mexican_hat, wave_kernel
from mhw.wavelets.transforms import cwt, dwt, icwt, idwt, kernel_rows

_logging.getLogger("mhw").addHandler(_logging.NullHandler())

__all__ = [
    # meshes
    "Mesh", "load_mesh", "save_mesh", "shapes", "data", "clean_mesh", "diagnose",
    # the spectrum
    "laplace_beltrami", "Spectrum", "spectrum",
    # kernels and transforms
    "Kernel", "heat", "mexican_hat", "biharmonic", "wave_kernel", "apply_kernel", "kernel_diagonal",
    "KernelResult", "kernel_rows", "cwt", "icwt", "dwt", "idwt",
    # applications
    "mean_curvature", "detect_features", "heat_kernel_signature", "mhw_signature",
    "decompose", "filter_shape", "keypoints", "analyze",
    # seeing it
    "plot", "view",
    # errors
    "MhwError", "MhwWarning", "InputError",
    "__version__",
]
