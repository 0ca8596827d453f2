"""What a long command says while JAX prepares its programs, and bars that count computation only.

The notes and the bar's clock read JAX's own monitoring events (`jax.monitoring`: a scalar
opens a span, a duration closes it) and the DEBUG line JAX logs on a persistent-cache miss.
Most checks here emit those events by hand, through JAX's public functions, so that the spans
last exactly as long as the check needs; one compiles a real program, which proves that the
event names and the miss line are the ones this JAX emits.
"""

import io
import logging
import time
import uuid

import jax
import jax.numpy as jnp
import pytest

from empowerment import progress
from empowerment.progress import Progress, preparation_seconds, preparing_notes

COMPILE, TRACE = progress._COMPILE, progress._TRACE


def _span(event: str, seconds: float, miss: bool = False) -> None:
    """A preparation span of `seconds`, as JAX records one (with its cache-miss line)."""
    jax.monitoring.record_scalar(event, time.time(), fun_name="f")
    if miss:
        logging.getLogger("jax._src.compiler").debug("PERSISTENT COMPILATION CACHE MISS for 'f' with key 'k'")
    time.sleep(seconds)
    jax.monitoring.record_event_duration_secs(event, seconds, fun_name="f")


def _notes(spans, **kwargs) -> list[str]:
    stream = io.StringIO()
    with preparing_notes("empowerment x", stream=stream, after_s=0.3, **kwargs):
        for event, seconds, miss in spans:
            _span(event, seconds, miss)
    return stream.getvalue().splitlines()


def test_a_compile_past_the_threshold_is_said_once_with_what_a_later_run_does():
    lines = _notes([(COMPILE, 0.8, True), (COMPILE, 0.8, True)])
    assert lines == ["empowerment x: compiling (first run; later runs load it from the cache)"]


def test_a_long_cache_read_is_said_as_loading_and_without_a_cache_as_compiling_again():
    assert _notes([(COMPILE, 0.8, False)]) == ["empowerment x: loading its compiled programs from the cache"]
    assert _notes([(COMPILE, 0.8, False)], cached=False) == [
        "empowerment x: compiling (the compilation cache is off)"]


def test_short_spans_and_a_disabled_block_say_nothing_and_tracing_adds_up():
    assert _notes([(COMPILE, 0.05, True)] * 3) == []
    assert _notes([(COMPILE, 0.8, True)], enabled=False) == []
    # Tracing arrives as many short spans: 0.15 s each, 0.3 s in all is said (and only once).
    assert _notes([(TRACE, 0.15, False)] * 6) == ["empowerment x: tracing its programs"]


def test_nested_spans_count_once():
    before = preparation_seconds()
    jax.monitoring.record_scalar(TRACE, time.time(), fun_name="outer")
    _span(TRACE, 0.2)
    _span(COMPILE, 0.2)
    jax.monitoring.record_event_duration_secs(TRACE, 0.5, fun_name="outer")
    spent = preparation_seconds() - before
    assert 0.4 <= spent < 0.7  # the outer span's ~0.4 s, not the sum of all three (0.8 s)


def test_a_bar_leaves_out_the_preparation_inside_its_calls():
    stream = io.StringIO()
    bar = Progress("landscape", stream=stream)
    bar(0, 100)
    _span(COMPILE, 0.6)  # a first chunk that compiled for 0.6 s and computed for ~0
    bar(50, 100)
    elapsed = bar._bar.format_dict["elapsed"]
    assert elapsed < 0.3, elapsed  # with the compile counted it would be >= 0.6 s
    bar.close()


def test_a_real_compile_is_seen_and_its_miss_is_recognized():
    # A program no run has compiled (a fresh constant), big enough to compile for a while.
    c = float(uuid.uuid4().int % 1000) / 1000.0

    def f(x):
        for i in range(400):
            x = jnp.sin(x * (1.0 + c) + i)
        return x

    clock = progress._CLOCK
    stream = io.StringIO()
    before = preparation_seconds()
    t0 = time.perf_counter()
    with preparing_notes("empowerment x", stream=stream, after_s=0.0, cached=jax.config.jax_compilation_cache_dir
                         is not None):
        jax.jit(f).lower(jnp.ones(3)).compile()
    wall = time.perf_counter() - t0
    spent = preparation_seconds() - before
    assert 0.5 * wall <= spent <= wall + 0.01  # the lowering and compiling is most of the call
    if jax.config.jax_compilation_cache_dir is not None:
        assert clock._missed, "JAX's persistent-cache miss line was not recognized"
    if wall > 0.5:  # the watcher polls every 0.25 s: a compile this long is said
        assert "compiling" in stream.getvalue()


@pytest.mark.parametrize("enabled, off", [(True, None), (False, None), (False, "1"), (True, "0")])
def test_the_command_line_wraps_its_commands_in_the_notes(monkeypatch, enabled, off):
    from empowerment.cli import main

    seen = {}

    class Recording:
        def __init__(self, label, **kwargs):
            seen.update(label=label, **kwargs)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

    monkeypatch.setattr(progress, "preparing_notes", Recording)
    if off is None:  # the suite keeps the notes off (conftest); these cases turn them on
        monkeypatch.delenv("EMPOWERMENT_NO_PREPARING_NOTES", raising=False)
    else:
        monkeypatch.setenv("EMPOWERMENT_NO_PREPARING_NOTES", off)
    argv = ["value", "pendulum", "--state", "0,0", "--no-cache"] + ([] if enabled or off == "1" else ["--quiet"])
    assert main(argv) == 0
    assert seen == {"label": "empowerment value", "enabled": enabled, "cached": False}


def test_the_notes_leave_the_logging_of_jax_as_it_was(caplog):
    # A user's root handler (caplog's) sees JAX's warnings within the block, not its DEBUG lines,
    # and the `jax` logger has its level, propagation and handlers back afterwards.
    logger = logging.getLogger("jax")
    state = (logger.level, logger.propagate, list(logger.handlers))
    with caplog.at_level(logging.WARNING):
        with preparing_notes("empowerment x", stream=io.StringIO()):
            logging.getLogger("jax.child").debug("PERSISTENT COMPILATION CACHE MISS for 'f' with key 'k'")
            logging.getLogger("jax.child").warning("a warning of JAX")
        assert progress._CLOCK._missed
    assert [r.getMessage() for r in caplog.records] == ["a warning of JAX"]
    assert (logger.level, logger.propagate, list(logger.handlers)) == state
