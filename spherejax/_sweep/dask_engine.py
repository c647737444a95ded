"""sweep(..., client=...): a sweep's chunks as Dask tasks, each worker writing its own rows.

Each pending chunk becomes one task. The task solves the chunk on its worker's devices (the same
compiled `chunks.sweep_chunk` a local sweep runs) and writes its rows straight into the store:
chunk-aligned regions, so no two tasks touch one zarr chunk and no lock is needed. It marks the
chunk done only after its rows are written, so a sweep stopped at any moment resumes as a local
one does. A task whose worker dies is run again elsewhere by Dask's scheduler (up to its
`distributed.scheduler.allowed-failures`, 3 by default); a chunk written twice holds the same
rows.

The model and the user's events travel pickled by cloudpickle (Dask's own serialiser) and are
unpickled only once the task has switched its process to float64: unpickled first, the model's
float64 arrays would become float32 on a worker that JAX started in float32.
"""

import uuid

import numpy as np

from .chunks import padded_rows, run_chunk, solve_arguments
from .store import SweepStore


def _solve_and_write(store: str, index: int, start: int, payload: bytes, y0s, params) -> int:
    """Run on a worker: solve the rows `start, start + len(y0s)` and write them as chunk
    `index` of the store."""
    import cloudpickle

    from .._caching import process as runtime

    runtime.start(every_core=False)  # float64 (and the compilation cache) before unpickling
    import jax
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    model, settings, events = cloudpickle.loads(payload)
    devices = np.array(jax.local_devices())
    sharding = NamedSharding(Mesh(devices, ("batch",)), PartitionSpec("batch"))
    rows = slice(0, len(y0s))
    padded = padded_rows(len(y0s), len(y0s), devices.size)
    out = run_chunk(model, y0s, params, rows, padded, sharding, solve_arguments(settings, events))
    SweepStore.existing(store).write(index, slice(start, start + len(y0s)), out)
    return index


def run_on_cluster(client, store, model, y0s, params, settings, events, chunks, bar) -> None:
    """Solve `chunks` ((index, rows) pairs) of a sweep as tasks of the Dask `client`, each
    writing its rows into `store`; returns once every one is written (or raises the first
    task's error)."""
    import cloudpickle
    from distributed import as_completed

    payload = cloudpickle.dumps((model, settings, events))
    run = uuid.uuid4().hex  # task keys of one run: a later run never meets an earlier one's
    futures = {}
    for index, rows in chunks:
        chunk_params = {path: values[rows] for path, values in params.items()}
        future = client.submit(
            _solve_and_write, str(store), index, rows.start, payload, y0s[rows], chunk_params,
            pure=False, key=f"spherejax-sweep-chunk-{index}-{run}",
        )  # fmt: skip
        futures[future] = rows.stop - rows.start
    for future in as_completed(futures):
        future.result()
        bar.update(futures[future])
