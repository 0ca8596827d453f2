"""The landscape store's background writer (`landscape_store.BlockWriter`, `for_each_todo`):
every block written by the time the loop returns or raises, write errors re-raised in the
caller with their own message, bounded memory. Fake stores, no zarr: fast."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from empowerment import outputs
from empowerment.experiments import landscape_store


class FakeStore:
    """Records writes; optionally slow, or failing at one block."""

    path = "fake"  # a store on disk: the loop writes through a BlockWriter

    def __init__(self, delay: float = 0.0, fail_at: int | None = None):
        self.delay, self.fail_at = delay, fail_at
        self.written, self.threads = {}, set()

    def write_block(self, i, values):
        self.threads.add(threading.current_thread().name)
        time.sleep(self.delay)
        if i == self.fail_at:
            raise outputs.OutputWriteError("fake", "No space left on device", 28)
        self.written[i] = np.array(values)


def evaluator(log=None, interrupt_at=None):
    def evaluate(indices):
        if interrupt_at is not None and indices[0] == interrupt_at:
            raise KeyboardInterrupt
        if log is not None:
            log.append(indices[0])
        return [np.full(3, float(i)) for i in indices]
    return evaluate


def writer_threads():
    return [t for t in threading.enumerate() if t.name == "landscape-block-writer"]


def test_every_block_is_written_in_the_background_and_reported():
    store, seen = FakeStore(delay=0.002), []
    n = landscape_store.for_each_todo(store, list(range(8)), evaluator(), 0, 1, seen.append)
    assert n == 8 and sorted(store.written) == list(range(8))
    assert all((store.written[i] == i).all() for i in range(8))
    assert sorted(seen) == list(range(8))  # on_block once per block, after it was written
    assert store.threads == {"landscape-block-writer"}
    assert not writer_threads()


def test_a_write_error_reaches_the_caller_with_its_message():
    store = FakeStore(fail_at=2)
    with pytest.raises(outputs.OutputWriteError, match="No space left on device"):
        landscape_store.for_each_todo(store, list(range(6)), evaluator(), 0, 1)
    assert 2 not in store.written and not (set(store.written) - {0, 1, 3, 4})  # nothing after the queue
    assert not writer_threads()


def test_an_interrupt_waits_for_the_queued_blocks():
    store = FakeStore(delay=0.02)
    with pytest.raises(KeyboardInterrupt):
        landscape_store.for_each_todo(store, list(range(10)), evaluator(interrupt_at=4), 0, 1)
    assert sorted(store.written) == [0, 1, 2, 3]  # all computed blocks written (with digests), none beyond
    assert not writer_threads()


def test_memory_is_bounded_by_the_queue():
    store, computed = FakeStore(delay=0.01), []
    ahead = []

    def evaluate(indices):
        ahead.append(len(computed) - len(store.written))
        computed.append(indices[0])
        return [np.zeros(2)]

    landscape_store.for_each_todo(store, list(range(12)), evaluate, 0, 1)
    assert max(ahead) <= landscape_store.BlockWriter.QUEUE_BLOCKS + 1


def test_an_in_memory_store_is_written_in_the_callers_thread():
    store = FakeStore()
    store.path = None
    landscape_store.for_each_todo(store, [0, 1], evaluator(), 0, 1)
    assert store.threads == {threading.current_thread().name}
