"""The applications of Section 6 and beyond, each a function of a :class:`mhw.Spectrum` and arrays.

Holds ``curvature`` (mean curvature from the MHW, Eq. 26 of Section 6.1), ``features``
(multi-scale keypoints, Fig. 8), ``signatures`` (HKS, the MHW signature, SI-HKS, WKS, the
multi-scale MHW descriptor), ``processing`` (residual shapes, band filters, smoothing and
exaggeration, Eqs. 24 and 27, Figs. 9–11), ``correspondence`` (matching by descriptors and its
geodesic errors), ``poses`` (deformed shapes for the benchmarks), ``pipeline`` (one call
from a mesh or a file to a result: ``decompose``, ``filter_shape``, ``keypoints``, ``analyze``;
the only place here that takes a mesh where a spectrum is made), ``tasks`` (the registry of what a
user runs: eigen, cwt, dwt, features, filter, signatures, each declared once for the command line,
the batch and the tests), ``params`` (the kinds of value the tasks' parameters take) and
``outputs`` (the files the tasks write: a writer per suffix).

May import: numpy, scipy, libigl, mhw.errors, mhw._files, mhw.mesh, mhw.spectral, mhw.wavelets.
"""

from mhw.apps import (
    correspondence,
    curvature,
    features,
    outputs,
    params,
    pipeline,
    poses,
    processing,
    signatures,
    tasks,
)
from mhw.apps.curvature import curvature_of, mean_curvature, vertex_normals
from mhw.apps.features import (
    Features,
    default_feature_scales,
    detect_features,
    features_of,
    heat_feature_scales,
    heat_kernel_features,
    repeatability,
    signature_features,
)
from mhw.apps.pipeline import Analysis, analyze, decompose, filter_shape, keypoints
from mhw.apps.processing import (
    band_magnitudes,
    eigenfunction_ramp,
    enhance_mesh,
    exaggerate_band,
    filter_mesh,
    residual_shapes,
    smooth_mesh,
    space_frequency_filter,
)
from mhw.apps.signatures import (
    finest_scale,
    heat_kernel_signature,
    mhw_signature,
    multiscale_mhw,
    scale_invariant_hks,
    signature_scales,
    wave_kernel_signature,
)

__all__ = ["curvature_of", "mean_curvature", "vertex_normals", "Features", "default_feature_scales",
           "detect_features", "features_of", "heat_feature_scales", "heat_kernel_features", "repeatability",
           "signature_features", "Analysis", "analyze", "decompose", "filter_shape", "keypoints",
           "band_magnitudes", "eigenfunction_ramp", "enhance_mesh", "exaggerate_band", "filter_mesh",
           "residual_shapes", "smooth_mesh",
           "space_frequency_filter", "heat_kernel_signature", "mhw_signature", "multiscale_mhw",
           "scale_invariant_hks", "signature_scales", "finest_scale", "wave_kernel_signature", "correspondence",
           "curvature",
           "features", "outputs", "params", "pipeline", "poses", "processing", "signatures", "tasks"]
