"""mhw: Mexican hat wavelets on manifolds (Hou & Qin, 2012).

The spectral core (meshes, the Laplace–Beltrami operator, its eigenbasis and
the on-disk spectral cache), the spectral kernels of Table 1 and the wavelet
transforms of Sections 3–5. See README.md for a tour.
"""

from __future__ import annotations

import logging

from mhw import budget, chebyshev, collection, correspondence, data, pipeline, plot, poses, shapes, viewer
from mhw.apply import KernelResult, apply_kernel
from mhw.cache import SpectralCache, default_cache_dir
from mhw.collection import batch
from mhw.curvature import curvature_of, mean_curvature, vertex_normals
from mhw.eigen import Eigenbasis, eigenbasis, eigenvalue_count, solve_eigenproblem
from mhw.errors import (
    CacheError,
    CacheWarning,
    InputError,
    InputTypeError,
    MeshError,
    MeshIOError,
    MeshWarning,
    MhwError,
    MhwWarning,
    OperatorError,
    OutputExistsError,
    SolverError,
)
from mhw.features import (
    Features,
    detect_features,
    features_of,
    heat_kernel_features,
    repeatability,
    signature_features,
)
from mhw.io import load_mesh, save_mesh
from mhw.kernels import (
    Kernel,
    biharmonic,
    dwt_band,
    heat,
    laplace_beltrami_kernel,
    mexican_hat,
    spectral_kernel,
    stack,
    wave_kernel,
)
from mhw.mesh import Mesh, from_pyvista, to_pyvista
from mhw.operator import LaplaceBeltrami, laplace_beltrami
from mhw.pipeline import Analysis, analyze, decompose, filter, filter_shape, keypoints
from mhw.processing import (
    band_magnitudes,
    eigenfunction_ramp,
    enhance_mesh,
    exaggerate_band,
    filter_mesh,
    residual_shapes,
    smooth_mesh,
    space_frequency_filter,
)
from mhw.repair import Diagnosis, clean_mesh, diagnose, largest_component, to_input_vertices
from mhw.signatures import (
    heat_kernel_signature,
    mhw_signature,
    multiscale_mhw,
    scale_invariant_hks,
    signature_scales,
    wave_kernel_signature,
)
from mhw.transforms import (
    CWTResult,
    DWTResult,
    convolve,
    cwt,
    cwt_scales,
    dwt,
    dwt_of,
    geometric_scales,
    icwt,
    icwt_error,
    idwt,
    kernel_diagonal,
    kernel_matrix,
    kernel_rows,
    required_k,
    truncation_bound,
    truncation_curve,
)
from mhw.viewer import view

__version__ = "0.1.0"

logging.getLogger("mhw").addHandler(logging.NullHandler())

__all__ = [
    "batch",
    "collection",
    "budget",
    "Analysis",
    "analyze",
    "stack",
    "features_of",
    "curvature_of",
    "dwt_of",
    "KernelResult",
    "apply_kernel",
    "Features",
    "InputError",
    "InputTypeError",
    "OutputExistsError",
    "band_magnitudes",
    "decompose",
    "detect_features",
    "eigenfunction_ramp",
    "enhance_mesh",
    "exaggerate_band",
    "filter",
    "filter_shape",
    "filter_mesh",
    "heat_kernel_signature",
    "multiscale_mhw",
    "scale_invariant_hks",
    "wave_kernel_signature",
    "signature_scales",
    "heat_kernel_features",
    "signature_features",
    "correspondence",
    "poses",
    "keypoints",
    "mean_curvature",
    "mhw_signature",
    "chebyshev",
    "data",
    "pipeline",
    "plot",
    "view",
    "viewer",
    "repeatability",
    "residual_shapes",
    "smooth_mesh",
    "space_frequency_filter",
    "vertex_normals",
    "CWTResult",
    "DWTResult",
    "Kernel",
    "biharmonic",
    "convolve",
    "cwt",
    "cwt_scales",
    "dwt",
    "dwt_band",
    "geometric_scales",
    "heat",
    "icwt",
    "icwt_error",
    "idwt",
    "kernel_diagonal",
    "kernel_matrix",
    "kernel_rows",
    "laplace_beltrami_kernel",
    "mexican_hat",
    "required_k",
    "spectral_kernel",
    "wave_kernel",
    "truncation_bound",
    "truncation_curve",
    "CacheError",
    "CacheWarning",
    "Diagnosis",
    "Eigenbasis",
    "LaplaceBeltrami",
    "Mesh",
    "MeshError",
    "MeshIOError",
    "MeshWarning",
    "MhwError",
    "MhwWarning",
    "OperatorError",
    "SolverError",
    "SpectralCache",
    "clean_mesh",
    "largest_component",
    "default_cache_dir",
    "diagnose",
    "eigenbasis",
    "eigenvalue_count",
    "from_pyvista",
    "laplace_beltrami",
    "load_mesh",
    "save_mesh",
    "shapes",
    "solve_eigenproblem",
    "to_input_vertices",
    "to_pyvista",
    "__version__",
]
