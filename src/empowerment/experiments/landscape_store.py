r"""A landscape streamed to a chunked zarr store as its blocks finish.

The store is an xarray dataset in zarr: one N-D variable over the grid's named dimensions
(with their coordinates, units and the landscape's attributes) and the run's key in its
attributes. It is cut into **blocks**: runs of whole rows along the first grid axis,
`block_rows` at a time, which are also the zarr chunks. So a block is one region write of whole
chunks, and processes that write different blocks never touch the same file.

Not yet computed values are the store's fill value, NaN; a block is **done** when it reads back
entirely finite (landscapes refuse non-finite values before they are written, and a chunk file
cut short by a kill fails to read and counts as not done). Resume therefore needs no other
record, works with any number of processes, and reads one block at a time: memory stays
bounded by a block whatever the grid.
"""

from __future__ import annotations

import contextlib
import math
import shutil
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from .. import outputs

KEY_ATTR = "empowerment_run_key"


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


class LandscapeStore:
    """A landscape's zarr store (see the module docstring).

    `path` the store's folder; `name` the variable; `dims`, `grid` its dimensions and sizes;
    `rows` the block height along `dims[0]`."""

    def __init__(self, path, name: str, dims: Sequence[str], grid: Sequence[int], rows: int):
        self.path, self.name = (None if path is None else Path(path)), name
        self.dims, self.grid, self.rows = tuple(dims), tuple(int(n) for n in grid), int(rows)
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

    def create(self, template, key: str) -> None:
        """Write the empty store (coordinates, attributes, no chunk files) from `template`: an
        xarray Dataset whose variable `name` may be a zero-stride broadcast of NaN."""
        ds = template.copy()
        ds.attrs[KEY_ATTR] = key
        with _writing(self.path):
            if self.path.is_dir():
                shutil.rmtree(self.path)
            elif self.path.exists():
                self.path.unlink()
            ds.to_zarr(self.path, mode="w", consolidated=False,
                       encoding={self.name: {"chunks": (self.rows, *self.grid[1:]), "fill_value": np.nan}})
        self._array = None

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

    def _values(self):
        if self._array is None:
            zarr = outputs.require("zarr")
            self._array = zarr.open_array(self.path, path=self.name, mode="r+")
        return self._array

    # ------------------------------------------------------------------ blocks

    def read_block(self, i: int) -> np.ndarray | None:
        """Block `i`'s values, None if its chunk cannot be read (cut short by a kill)."""
        r0, r1 = self.blocks[i]
        try:
            return np.asarray(self._values()[r0:r1])
        except Exception:
            return None

    def done(self, i: int) -> bool:
        block = self.read_block(i)
        return block is not None and bool(np.isfinite(block).all())

    def todo(self) -> list[int]:
        """The blocks not done, in order (reads the store one block at a time)."""
        return [i for i in range(len(self.blocks)) if not self.done(i)]

    def write_block(self, i: int, values: np.ndarray) -> None:
        """Write block `i` (its states' values in C order of the grid) as whole zarr chunks;
        a refused write raises `outputs.OutputWriteError` naming the store and the reason."""
        r0, r1 = self.blocks[i]
        block = np.asarray(values, dtype=float).reshape((r1 - r0, *self.grid[1:]))
        with _writing(self.path):
            self._values()[r0:r1] = block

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

    def dataset(self):
        ds = self._template.copy()
        ds[self.name] = (ds[self.name].dims, self._array, ds[self.name].attrs)
        return ds


def for_each_todo(store: LandscapeStore, todo: Sequence[int], evaluate: Callable[[list[int]], list[np.ndarray]],
                  process: int, processes: int, on_block: Callable[[int], None] | None = None, *,
                  lockstep: bool = True, per_step: int = 1) -> int:
    """Compute and write this process's share of `todo`, `per_step` blocks at a time (one per
    device): at step s, the blocks `todo[(s·processes + process)·per_step + j]`, j < per_step.
    With `lockstep` (an SPMD program, which every process must run at every step, with the
    same shapes) all processes run as many steps as the largest share, and positions past the
    end of `todo` evaluate its last block again without writing it; otherwise each process
    runs only its own blocks. `evaluate(indices)` returns their values. Returns the number of
    blocks this process wrote."""
    group = processes * per_step
    steps = -(-len(todo) // group) if todo else 0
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
                store.write_block(todo[k], v)
                written += 1
                if on_block is not None:
                    on_block(todo[k])
    return written
