"""Collections of meshes: one task on many files, on Dask distributed, results in Zarr and Parquet.

Holds ``collection``: :func:`run` (the task on every input, resumable, each mesh's results
written atomically), :func:`open_results` and :func:`validate` (reading a results folder back),
and the task that runs on one mesh in a worker.

May import: mhw.errors, mhw._files, mhw.mesh, mhw.spectral, mhw.wavelets, mhw.apps; dask and
distributed only inside its functions (an optional extra: ``pip install mhw[batch]``).
"""

from mhw.batch.collection import TASKS, BatchParams, BatchReport, open_results, run, validate

__all__ = ["run", "open_results", "validate", "TASKS", "BatchParams", "BatchReport"]
