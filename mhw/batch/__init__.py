"""Collections of meshes: one task over many files on Dask distributed (``mhw.batch.run``, ``mhw batch``).

Holds its modules, one idea each: :mod:`~mhw.batch.params` (the task and its parameters, from
:data:`mhw.apps.tasks.TASKS`, and the folder and memory, checked first), :mod:`~mhw.batch.inputs`
(the mesh files), :mod:`~mhw.batch.worker` (the task on one mesh in a worker),
:mod:`~mhw.batch.store` (the Zarr store and the Parquet tables), :mod:`~mhw.batch.interrupts`
(a clean Ctrl-C) and :mod:`~mhw.batch.runner` (the cluster and the run).

May import: mhw.errors, mhw._files, mhw.mesh, mhw.spectral, mhw.wavelets, mhw.apps; dask and
distributed only inside its functions (an optional extra: ``pip install mhw[batch]``).

    mhw batch features ~/shapes/ -o out/                 # every mesh file below the folder
    mhw batch cwt "scans/*.ply" list.txt -o cwt/ --scales 5,10,20,40,80 --clean

    report = mhw.batch.run("features", "shapes/", "out/")   # a LocalCluster on this machine
    print(report.summary())
    client = distributed.Client("tcp://head-node:8786")   # or any Dask cluster you have
    report = mhw.batch.run("dwt", ["a.obj", "b.ply"], "out-dwt/", client=client, scales=[10, 40, 160])

A batch runs one of :data:`mhw.apps.tasks.TASKS` over many meshes: ``eigen`` (fills the spectral cache),
``features`` (keypoints), ``signatures`` (HKS and MHW signature per vertex, with their bounds),
``cwt`` and ``dwt`` (of the coordinates) and ``filter``, with the single-mesh commands' options.
Inputs are files, folders (every mesh file below them), globs and .txt files of one path a line.
Each mesh is a Dask task that computes the task's declaration, as the single-mesh command does,
so its arrays are those of the command's .npz (tests/batch/test_collection.py compares them).

Where it runs. By default on a ``LocalCluster`` of worker processes on this machine (one per
core, one thread and one BLAS thread each, the memory shared out among them: ``--workers``,
``--memory-limit``; the dashboard's address is printed). ``client=`` or ``--scheduler ADDRESS``
runs the same batch on any Dask cluster (dask-jobqueue, Kubernetes, dask-gateway). For one shared
spectral cache start every worker with ``MHW_CACHE_DIR=/shared/mhw-cache`` in its environment
(e.g. ``SLURMCluster(job_script_prologue=["export MHW_CACHE_DIR=/shared/mhw-cache"])``), or pass
``--cache-dir``, which travels with each task.
Inside a worker the eigen-solver runs in that process (a Dask worker is daemonic and may not have
children); one large mesh's slices are spread over several workers only when there are fewer
meshes than workers. The largest meshes go first. On workers of several threads, start them with a
memory resource (``dask worker ... --nthreads 4 --resources memory=16e9``): each mesh then asks for
its estimate, so that the meshes a worker runs at once fit in its memory together.

The output folder holds

- ``results.zarr``: one Zarr group per mesh, named by the SHA-256 of the file's
  bytes (a copy of a file is computed once), with the task's arrays in chunks of whole scales of
  at most 8 MB (:func:`mhw.wavelets.chunked.chunk_shape`: a few files per array, not one per vertex)
  and, as attributes, the source path, the vertex count, the task's parameters, the mhw version
  and the seconds and peak memory; :func:`open_results` opens them all as lazy Dask arrays;
- ``manifest.parquet``: a row per input (path, hash, vertices, status, seconds, peak memory,
  error, warnings); ``features.parquet``: a row per keypoint of every mesh (the columns of
  ``mhw features --out``); ``filtered/``: the filtered meshes of task ``filter``.

**Safe and resumable.** A group is written in ``.partial/`` and renamed into the
store once complete, so a run interrupted at any moment leaves nothing in the
store that looks complete and is not; a rerun of the same command skips every mesh whose group is
complete (and, unless ``retry_failed`` / ``--retry-failed``, every mesh that failed before);
:func:`validate` checks a folder. One batch at a time writes a folder (a lock file; a second one is
refused), and a store made with other parameters is refused unless ``force`` / ``--force``, which
replaces its results. Only the client writes: the workers compute and send their arrays back.

**Checked first, interrupted cleanly.** Every parameter, the memory limit and the output folder are
checked (:func:`mhw.batch.params.validate_batch`) before a file is written or a cluster started. The workers block
SIGINT, so a terminal's Ctrl-C (sent to the whole process group) reaches the client alone:
it writes its tables, closes the cluster and raises KeyboardInterrupt (the CLI prints one
line, "mhw: interrupted", and exits 130; 0 when everything succeeded, 1 when something failed).
SIGTERM and SIGHUP stop it alike (:mod:`mhw._stop`; exit 143 and 129). A mesh that a stop left
unfinished is "interrupted" in the manifest, not failed, and the next run computes it.

**Failures stay local.** A mesh that cannot be read or solved becomes a failed
row with its :class:`~mhw.MhwError` message, and the batch goes on; a worker that dies (killed, out
of memory) has its task retried up to ``retries`` times (``--retries``, default 2), then recorded as
failed (on a cluster of your own, its ``distributed.scheduler.allowed-failures`` decides). A mesh
whose estimated memory (from its vertex count and K) exceeds a worker's limit is refused before it
runs, with the estimate. The measured figures (task time per mesh, the cluster's start) are in
benchmarks/README.md, each with its command (``bench_batch.py``).
"""

from mhw.apps.tasks import TASKS
from mhw.batch.params import BatchParams
from mhw.batch.runner import BatchReport, run
from mhw.batch.store import open_results, validate

__all__ = ["run", "open_results", "validate", "TASKS", "BatchParams", "BatchReport"]
