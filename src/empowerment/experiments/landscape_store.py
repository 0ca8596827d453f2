r"""A landscape streamed to a chunked zarr store as its blocks finish.

The store is an xarray dataset in zarr: one N-D variable over the grid's named dimensions
(with their coordinates, units and the landscape's attributes) and the run's key in its
attributes. It is cut into **blocks**: runs of whole rows along the first grid axis,
`block_rows` at a time, which are also the zarr chunks. So a block is one region write of whole
chunks, and processes that write different blocks never touch the same file.

**What a resume trusts.** Not yet computed values are the store's fill value, NaN. A store is
resumed from only when its metadata is exactly what this run would write (`metadata_problem`:
every node's zarr metadata — dtype, shape, chunks, fill value, codecs, dimension names and
attributes such as `_FillValue`, `units`, `scale_factor` — the same, and the coordinates'
values the same bit for bit; only the time-stamped `history` attribute may differ), and the
run key in its attributes is this run's. A block is then **done** when it reads back, is
entirely finite, and its digest file `NAME/.blocks/I.sha256` holds `block_digest(run key, I,
values)`: SHA-256 over the run key, the block's index and its values' dtype, shape and bytes,
written (atomically) after the block's data, one file per block, so processes writing
different blocks never share one. A block from another run, another place in the grid or cut
short by a kill fails that and is computed again (`audit` says why). This is integrity, not
authentication: someone who knows the run key can forge a digest.

Resume therefore needs no other record, works with any number of processes, and reads one
block at a time: memory stays bounded by a block whatever the grid.

**Writing.** `for_each_todo` writes a store's blocks from a background `BlockWriter`, so that
compressing and writing one block overlaps computing the next; at most
`BlockWriter.QUEUE_BLOCKS` + 1 blocks wait in memory, and every block handed to it is written
with its digest before the loop returns or raises (an interrupt included): what a resume finds
is what a synchronous write would have left.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import json
import math
import shutil
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from .. import outputs

KEY_ATTR = "empowerment_run_key"
#: The folder, inside the variable's, of the blocks' digest files (`I.sha256` for block I).
DIGESTS = ".blocks"
#: Group attributes that differ between runs of the same computation (not what was computed).
VOLATILE_ATTRS = ("history",)
#: Why a block that holds something is computed again, as the resume's note says it.
DAMAGE = {"unreadable": "unreadable", "no digest": "without a digest",
          "wrong digest": "whose digest does not match (another run's or another block's values)",
          "not finite": "with non-finite values"}


@contextlib.contextmanager
def _writing(path):
    """Turn a refused write into `outputs.OutputWriteError` (disk full, read-only, ...)."""
    try:
        yield
    except OSError as exc:
        raise outputs.OutputWriteError(path, exc.strerror or str(exc), exc.errno) from exc


def block_rows(grid: Sequence[int], block_states: int) -> int:
    """Rows of the first axis per block: about `block_states` states, at least one row."""
    per_row = math.prod(grid[1:])
    return max(1, min(int(grid[0]), block_states // per_row))


def block_digest(key: str, i: int, values: np.ndarray) -> str:
    """SHA-256 (hex) of block `i` of the run `key`: over a version tag, the key, the index and
    the values' dtype and shape, each length-prefixed (so no two inputs run together), then
    the values' bytes (little-endian float64, C order)."""
    a = np.ascontiguousarray(values, dtype="<f8")
    h = hashlib.sha256()
    for part in (b"empowerment landscape block 1", key.encode("utf-8", "surrogateescape"), str(int(i)).encode(),
                 f"{a.dtype.str}{a.shape}".encode()):
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    h.update(a.tobytes())
    return h.hexdigest()


def _canonical(obj):
    """Zarr metadata as plain JSON values (tuples as lists, NaN as zarr spells it)."""
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def _first_difference(node: str, got: dict, want: dict) -> str | None:
    """The first field (or attribute) of zarr node `node` whose value differs, in words."""
    for field in sorted(set(got) | set(want)):
        g, w = got.get(field), want.get(field)
        if field == "attributes" and isinstance(g, dict) and isinstance(w, dict):
            for attr in sorted(set(g) | set(w)):
                if g.get(attr) != w.get(attr):
                    return (f"{node}'s attribute {attr} is {json.dumps(g.get(attr))}, this run writes "
                            f"{json.dumps(w.get(attr))}")
        elif g != w:
            return f"{node}'s {field} is {json.dumps(g)}, this run writes {json.dumps(w)}"
    return None


class LandscapeStore:
    """A landscape's zarr store (see the module docstring).

    `path` the store's folder; `name` the variable; `dims`, `grid` its dimensions and sizes;
    `rows` the block height along `dims[0]`; `key` the run's key, which the blocks' digests
    prove (None: the key the store was made for, read from it)."""

    def __init__(self, path, name: str, dims: Sequence[str], grid: Sequence[int], rows: int, key: str | None = None):
        self.path, self.name = (None if path is None else Path(path)), name
        self.dims, self.grid, self.rows = tuple(dims), tuple(int(n) for n in grid), int(rows)
        self.run_key = key
        self._array = None

    # ------------------------------------------------------------------ layout

    @property
    def blocks(self) -> list[tuple[int, int]]:
        """The blocks' row ranges [r0, r1) along the first axis."""
        n = self.grid[0]
        return [(r0, min(r0 + self.rows, n)) for r0 in range(0, n, self.rows)]

    def block_states(self, i: int) -> int:
        r0, r1 = self.blocks[i]
        return (r1 - r0) * math.prod(self.grid[1:])

    # ------------------------------------------------------------------ create / open

    def _encoding(self) -> dict:
        return {self.name: {"chunks": (self.rows, *self.grid[1:]), "fill_value": np.nan}}

    def create(self, template, key: str) -> None:
        """Write the empty store (coordinates, attributes, no chunk files) from `template`: an
        xarray Dataset whose variable `name` may be a zero-stride broadcast of NaN."""
        ds = template.copy()
        ds.attrs[KEY_ATTR] = key
        with _writing(self.path):
            if self.path.is_dir():
                shutil.rmtree(self.path)
            elif self.path.exists() or self.path.is_symlink():
                self.path.unlink()
            ds.to_zarr(self.path, mode="w", consolidated=False, encoding=self._encoding())
        self.run_key, self._array = key, None

    def key(self) -> str | None:
        """The run key the store was made for, None if there is no readable store."""
        zarr = outputs.require("zarr")
        try:
            group = zarr.open_group(self.path, mode="r")
            array = group[self.name]
        except Exception:  # missing, foreign or damaged: not this run's store
            return None
        if tuple(array.shape) != self.grid or tuple(array.chunks) != (self.rows, *self.grid[1:]):
            return None
        return group.attrs.get(KEY_ATTR)

    def _nodes(self, group) -> dict[str, dict]:
        """Every node of a zarr group ("/" the group itself) as its metadata in plain JSON, less
        the `VOLATILE_ATTRS`; every array but the variable with the sha256 of its values."""
        docs = {"/": _canonical(group.metadata.to_dict())}
        for attr in VOLATILE_ATTRS:
            docs["/"].get("attributes", {}).pop(attr, None)
        for name, node in group.members(max_depth=None):
            docs[name] = _canonical(node.metadata.to_dict())
            if name != self.name and hasattr(node, "dtype"):
                docs[name]["values_sha256"] = hashlib.sha256(np.ascontiguousarray(node[...]).tobytes()).hexdigest()
        return docs

    def metadata_problem(self, template, key: str) -> str | None:
        """None when the store's metadata is exactly what `create(template, key)` writes (see
        `_nodes`), else the first difference in words. An unreadable store is a difference."""
        zarr = outputs.require("zarr")
        reference = template.copy()
        reference.attrs[KEY_ATTR] = key
        memory = zarr.storage.MemoryStore()
        reference.to_zarr(memory, mode="w", consolidated=False, encoding=self._encoding())
        want = self._nodes(zarr.open_group(memory, mode="r"))
        try:
            got = self._nodes(zarr.open_group(self.path, mode="r"))
        except Exception as exc:  # noqa: BLE001 - missing, foreign or damaged metadata or coordinates
            return f"is not a readable zarr store ({type(exc).__name__})"
        for node in sorted(set(got) | set(want)):
            if node not in want:
                return f"holds {node}, which this run does not write"
            if node not in got:
                return f"lacks {node}"
            diff = _first_difference(node, got[node], want[node])
            if diff:
                return f"has metadata this run would not write ({diff})"
        return None

    def unusable(self, template, key: str) -> str | None:
        """Why this run may not resume from the store (as the rest of a sentence naming it), or
        None: a missing or unreadable store, another run's key, metadata this run would not write."""
        if not self.path.exists():
            return "does not exist"
        stored = self.key()
        if stored is None:
            return "is not a readable landscape store of this grid (damaged, or made for another grid)"
        if stored != key:
            return "was made by another run (other settings, inputs or library version)"
        return self.metadata_problem(template, key)

    def _values(self):
        if self._array is None:
            zarr = outputs.require("zarr")
            self._array = zarr.open_array(self.path, path=self.name, mode="r+")
        return self._array

    # ------------------------------------------------------------------ blocks

    def _digest_path(self, i: int) -> Path:
        return self.path / self.name / DIGESTS / f"{int(i)}.sha256"

    def _proving_key(self) -> str:
        key = self.run_key if self.run_key is not None else self.key()
        if key is None:
            raise outputs.OutputWriteError(self.path, "no run key to prove its blocks with (not a landscape store)")
        return key

    def read_block(self, i: int) -> np.ndarray | None:
        """Block `i`'s values, None if its chunk cannot be read (cut short by a kill)."""
        r0, r1 = self.blocks[i]
        try:
            return np.asarray(self._values()[r0:r1])
        except Exception:
            return None

    def block_problem(self, i: int) -> str | None:
        """None when block `i` is done (module docstring), else why it is computed: "empty"
        (never written: all fill value, no digest), or a key of `DAMAGE`."""
        values = self.read_block(i)
        try:
            stored = self._digest_path(i).read_text(encoding="ascii").strip()
        except (OSError, UnicodeDecodeError):
            stored = None
        if values is None:  # a chunk file that exists but does not decode (a missing one reads as fill)
            return "unreadable"
        if stored is None:
            return "empty" if np.isnan(values).all() else "no digest"
        if stored != block_digest(self._proving_key(), i, values):
            return "wrong digest"
        return None if np.isfinite(values).all() else "not finite"

    def done(self, i: int) -> bool:
        return self.block_problem(i) is None

    def audit(self) -> tuple[list[int], collections.Counter]:
        """(the blocks not done, in order; how many of them are damaged, by `DAMAGE` key),
        reading the store one block at a time."""
        todo, damaged = [], collections.Counter()
        for i in range(len(self.blocks)):
            problem = self.block_problem(i)
            if problem is not None:
                todo.append(i)
                if problem != "empty":
                    damaged[problem] += 1
        return todo, damaged

    def todo(self) -> list[int]:
        """The blocks not done, in order (reads the store one block at a time)."""
        return self.audit()[0]

    def write_block(self, i: int, values: np.ndarray) -> None:
        """Write block `i` (its states' values in C order of the grid) as whole zarr chunks,
        then its digest file; a refused write raises `outputs.OutputWriteError` naming the
        store and the reason. The old digest goes first: a kill in between leaves a block
        without one, which a resume computes again."""
        r0, r1 = self.blocks[i]
        block = np.asarray(values, dtype=float).reshape((r1 - r0, *self.grid[1:]))
        digest = self._digest_path(i)
        key = self._proving_key()
        with _writing(self.path):
            digest.unlink(missing_ok=True)
            self._values()[r0:r1] = block
        outputs.write_text(digest, block_digest(key, i, block) + "\n")

    def iter_blocks(self) -> Iterator[tuple[int, np.ndarray]]:
        for i in range(len(self.blocks)):
            yield i, self.read_block(i)

    # ------------------------------------------------------------------ results

    def dataset(self):
        """The store as an xarray Dataset, read lazily (values load on access)."""
        xr = outputs.require("xarray")
        ds = xr.open_zarr(self.path, consolidated=False, chunks=None)
        ds.attrs.pop(KEY_ATTR, None)
        return ds

    def summary(self) -> dict:
        """Max (with its grid index), min and, with three or more axes, for every pair of axes
        (i < j) the maximum over the other axes (the marginal maxima an N-D figure shows; a 2-D
        figure draws the field itself), in one pass over the blocks."""
        n = len(self.grid)
        pairs = {(i, j): np.full((self.grid[i], self.grid[j]), -np.inf)
                 for i in range(n) for j in range(i + 1, n)} if n > 2 else {}
        best, best_at, low = -np.inf, None, np.inf
        for b, block in self.iter_blocks():
            r0, _ = self.blocks[b]
            k = int(np.argmax(block))
            if block.flat[k] > best:
                best = float(block.flat[k])
                best_at = (r0 + np.unravel_index(k, block.shape)[0], *np.unravel_index(k, block.shape)[1:])
            low = min(low, float(block.min()))
            for (i, j), acc in pairs.items():
                others = tuple(a for a in range(n) if a not in (i, j))
                reduced = block.max(axis=others) if others else block
                if i == 0:
                    acc[r0:r0 + block.shape[0]] = np.maximum(acc[r0:r0 + block.shape[0]], reduced)
                else:
                    np.maximum(acc, reduced, out=acc)
        return {"max": best, "argmax_index": tuple(int(v) for v in best_at), "min": low, "pair_maxima": pairs}


class InMemoryStore(LandscapeStore):
    """The store's interface over a NumPy array: a landscape kept in memory only (`template`
    the Dataset whose variable `name` it fills, `rows` the block height)."""

    def __init__(self, template, name: str, rows: int):
        super().__init__(None, name, template[name].dims, template[name].shape, rows)
        self._template = template
        self._array = np.full(self.grid, np.nan)

    @classmethod
    def of(cls, ds):
        """A finished in-memory Dataset as a store (for its `summary`)."""
        name = next(iter(ds.data_vars))
        store = cls(ds, name, ds[name].shape[0])
        store._array = np.asarray(ds[name].values, dtype=float)
        return store

    def block_problem(self, i: int) -> str | None:
        """None when block `i` is all finite (written), else "empty"."""
        return None if np.isfinite(self.read_block(i)).all() else "empty"

    def write_block(self, i: int, values: np.ndarray) -> None:
        r0, r1 = self.blocks[i]
        self._array[r0:r1] = np.asarray(values, dtype=float).reshape((r1 - r0, *self.grid[1:]))

    def dataset(self):
        ds = self._template.copy()
        ds[self.name] = (ds[self.name].dims, self._array, ds[self.name].attrs)
        return ds


class BlockWriter:
    """Writes blocks to a store from a background thread, so that computing the next block
    overlaps writing this one (zarr's compression, the file writes, the digest).

    A context manager: `submit(i, values)` queues block `i` (waiting while `QUEUE_BLOCKS` are
    queued: memory stays bounded by a few blocks) and re-raises, in the caller's thread, the
    first error a write raised (the store's own `outputs.OutputWriteError`, message unchanged);
    blocks queued after a failed one are not written. Leaving the block, normally or by an
    exception (an interrupt included), waits until every queued block is written with its
    digest, so what a resume finds is what a synchronous run would have left; a write error
    then is raised unless another exception is already on its way. `done()` gives the blocks
    written since the last call, for progress reports in the caller's thread."""

    #: Blocks queued at most (besides the one being written).
    QUEUE_BLOCKS = 2

    def __init__(self, store: LandscapeStore):
        import queue
        import threading

        self.store, self.error, self.written = store, None, 0
        self._queue = queue.Queue(maxsize=self.QUEUE_BLOCKS)
        self._done = collections.deque()
        self._thread = threading.Thread(target=self._run, name="landscape-block-writer", daemon=True)
        self._thread.start()

    def _run(self):
        while True:
            item = self._queue.get()
            if item is None:
                return
            if self.error is None:  # after a failure, later blocks are dropped
                try:
                    self.store.write_block(*item)
                    self._done.append(item[0])
                except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
                    self.error = exc

    def _raise(self):
        if self.error is not None:
            raise self.error

    def submit(self, i: int, values: np.ndarray) -> None:
        """Queue block `i` for writing; raises a previous write's error."""
        self._raise()
        self._queue.put((i, np.array(values, dtype=float)))
        self.written += 1

    def done(self) -> list[int]:
        """The blocks written since the last call, in the order written."""
        out = []
        while self._done:
            out.append(self._done.popleft())
        return out

    def close(self) -> None:
        """Write every queued block, stop the thread (idempotent)."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        self.close()
        if kind is None:
            self._raise()
        return False


def for_each_todo(store: LandscapeStore, todo: Sequence[int], evaluate: Callable[[list[int]], list[np.ndarray]],
                  process: int, processes: int, on_block: Callable[[int], None] | None = None, *,
                  lockstep: bool = True, per_step: int = 1) -> int:
    """Compute and write this process's share of `todo`, `per_step` blocks at a time (one per
    device): at step s, the blocks `todo[(s·processes + process)·per_step + j]`, j < per_step.
    With `lockstep` (an SPMD program, which every process must run at every step, with the
    same shapes) all processes run as many steps as the largest share, and positions past the
    end of `todo` evaluate its last block again without writing it; otherwise each process
    runs only its own blocks. `evaluate(indices)` returns their values. A store on disk is
    written from a `BlockWriter` (in the background, every block written when this returns or
    raises); a store in memory, or any object with a `write_block` and no `path`, in this
    thread. `on_block(i)` is called in this thread once block i is written. Returns the
    number of blocks this process wrote."""
    group = processes * per_step
    steps = -(-len(todo) // group) if todo else 0
    on_disk = getattr(store, "path", None) is not None
    with (BlockWriter(store) if on_disk else contextlib.nullcontext()) as writer:
        written = 0
        for s in range(steps):
            positions = [(s * processes + process) * per_step + j for j in range(per_step)]
            real = [k for k in positions if k < len(todo)]
            if not real and not lockstep:
                break
            chosen = positions if lockstep else real
            values = evaluate([todo[min(k, len(todo) - 1)] for k in chosen])
            for k, v in zip(chosen, values):
                if k < len(todo):
                    written += 1
                    if writer is None:
                        store.write_block(todo[k], v)
                        _report(on_block, [todo[k]])
                    else:
                        writer.submit(todo[k], v)
                        _report(on_block, writer.done())
    if writer is not None:
        _report(on_block, writer.done())
    return written


def _report(on_block, indices) -> None:
    if on_block is not None:
        for i in indices:
            on_block(i)
