r"""One sharded code path for batched work on 1 to N devices in 1 to N processes.

A batch of independent items (states of a landscape, initial states of episodes) is laid out
as one global array over a 1-D `jax.sharding.Mesh` with axis name ``"batch"``; the vmapped,
jitted function runs on it as one SPMD program, each device on its own rows. There is no
per-device loop and one compiled program per batch shape.

Within one process the mesh holds that process's devices (`local_mesh`). When JAX's
distributed runtime is running (`empowerment.distributed.initialize`), `global_mesh` spans the
devices of every process; each process then passes only *its own rows* (its
`process_rows(global_rows)`) and gets back the results of those rows: nothing is gathered
across processes. The rows of process p are the p-th contiguous part of the global batch, in
the order of `jax.devices()` (process index, then local device).

Conventions: the leading axis of every array argument is the batch axis; a batch is padded to
a multiple of the device count by repeating its last row, and the padding is cut from the
results, so the caller sees exactly its rows.
"""

from __future__ import annotations

import functools
from typing import Callable, Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

#: The mesh axis along which batches are split.
BATCH_AXIS = "batch"


def local_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """A 1-D mesh over `devices` (default: this process's, `jax.local_devices()`).

    **Arguments:**

    - `devices`: the devices of the mesh, all of this process; `None` (default) for all local
      devices.

    **Returns:** a `jax.sharding.Mesh` with the one axis `BATCH_AXIS`.

    **Example:**

        mesh = emp.sharding.local_mesh()
        mesh.devices.size            # the number of local devices
    """
    devices = list(jax.local_devices() if devices is None else devices)
    return Mesh(np.array(devices), (BATCH_AXIS,))


def global_mesh(per_process: int | None = None) -> Mesh:
    """A 1-D mesh over the devices of every process (`jax.devices()`; one process: the local
    devices), ordered by process index so that each process's devices are contiguous.

    **Arguments:**

    - `per_process`: take only the first this many devices of each process (e.g. 1 for a
      program that must run on one device per process, see `devices.devices_for`); `None`
      (default) for all.

    **Returns:** a `jax.sharding.Mesh` with the one axis `BATCH_AXIS`.
    """
    devices = sorted(jax.devices(), key=lambda d: (d.process_index, d.id))
    if per_process is not None:
        devices = [d for d in devices
                   if sum(e.process_index == d.process_index and e.id < d.id for e in devices) < per_process]
    return Mesh(np.array(devices), (BATCH_AXIS,))


def _local_count(mesh: Mesh) -> int:
    return sum(d.process_index == jax.process_index() for d in mesh.devices.flat)


def padded_rows(rows: int, mesh: Mesh) -> int:
    """`rows` rounded up to a multiple of the mesh's devices in this process (the rows one
    process passes must split evenly over its devices)."""
    k = _local_count(mesh)
    return -(-rows // k) * k


@functools.lru_cache(maxsize=64)
def _program(fn: Callable, mesh: Mesh, static: tuple, n_shared: int, n_args: int):
    sharding = NamedSharding(mesh, P(BATCH_AXIS))
    batched = jax.vmap(functools.partial(fn, **dict(static)), in_axes=(None,) * n_shared + (0,) * n_args)
    # One compiled program per function, mesh and argument shapes (jit's own cache); the shared
    # arguments are replicated on every device.
    return jax.jit(batched, out_shardings=sharding), sharding


def map_rows(fn: Callable, args: Sequence, mesh: Mesh | None = None, *, shared: Sequence = (),
             **static) -> object:
    """`jax.vmap(fn)` over the leading axis of each of `args`, as one SPMD program on `mesh`.

    Each process calls it with its own rows (the same number of rows in every process when the
    mesh spans several); the rows are padded to split evenly over the process's devices and the
    padding is cut off again.

    **Arguments:**

    - `fn`: the one-item function, `fn(*items, **static)`, JAX-traceable. Keep the same object
      across calls to reuse its compiled program.
    - `args`: arrays (or pytrees of arrays) whose leaves share the leading (batch) axis, on the
      host or anywhere.
    - `mesh`: the mesh (default: `local_mesh()`).
    - `shared`: leading arguments passed to `fn` unbatched and traced (e.g. a system pytree
      whose parameter values change between calls without recompiling), replicated.
    - `static`: keyword arguments passed to `fn` unbatched and static; they must be hashable.

    **Returns:** the pytree `fn` returns, each leaf a NumPy array with the batch axis first,
    holding this process's rows only.

    **Example:**

        f = lambda x: jnp.sum(x ** 2)
        emp.sharding.map_rows(f, [np.arange(6.0).reshape(3, 2)])   # array([ 1., 13., 41.])
    """
    mesh = local_mesh() if mesh is None else mesh
    program, sharding = _program(fn, mesh, tuple(sorted(static.items())), len(shared), len(args))
    leaves, treedef = jax.tree_util.tree_flatten(list(args))
    leaves = [np.asarray(leaf) for leaf in leaves]
    rows = leaves[0].shape[0]
    if rows == 0 or any(leaf.shape[:1] != (rows,) for leaf in leaves):
        raise ValueError(f"map_rows needs a non-empty leading batch axis shared by every argument, got shapes "
                         f"{[leaf.shape for leaf in leaves]}")
    pad = padded_rows(rows, mesh) - rows
    if pad:
        leaves = [np.concatenate([leaf, np.repeat(leaf[-1:], pad, axis=0)]) for leaf in leaves]
    global_args = [jax.make_array_from_process_local_data(sharding, leaf) for leaf in leaves]
    out = program(*shared, *jax.tree_util.tree_unflatten(treedef, global_args))
    return jax.tree_util.tree_map(lambda a: local_rows(a)[:rows], out)


def local_rows(array: jax.Array) -> np.ndarray:
    """The rows of a batch-sharded global array that live in this process, in order, on the
    host."""
    shards = sorted(array.addressable_shards, key=lambda s: s.index[0].start or 0)
    return np.concatenate([np.asarray(s.data) for s in shards])
