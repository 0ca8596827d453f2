"""The persistent compilation cache (`empowerment.compile_cache`): on by default for the CLI,
shared between processes (the fast `sincos` programs included), off with `--no-cache` or
`EMPOWERMENT_NO_CACHE=1`, and a cache that cannot be used is one note, never a failure.

The processes that use a cache run apart from the suite (a fresh process each, with a folder of
its own), so the suite's own cache is not touched; wall times are printed, never asserted.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from empowerment import compile_cache

#: One process of the CLI and the library: `empowerment value` through `main` (which turns the
#: cache on, from EMPOWERMENT_CACHE_DIR, and asks for one device per core), then a sincos program
#: over a batch sharded on those devices; JAX's cache events are counted for each part.
_PROCESS = textwrap.dedent("""
    import json, sys, time
    start = time.perf_counter()
    import jax
    events = {}
    jax.monitoring.register_event_listener(lambda name, **_: events.__setitem__(name, events.get(name, 0) + 1))
    from empowerment.cli import main
    code = main(["value", "pendulum", "--state", "0.3,0", "--dt", "0.01", "--json"])
    cli = dict(events)
    import jax.numpy as jnp, numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec as P
    from empowerment._fastmath import sincos
    sharded = NamedSharding(Mesh(np.array(jax.devices()), ("b",)), P("b"))
    f = jax.jit(jax.vmap(lambda v: sincos(v)[0] + sincos(2.0 * v)[1]), out_shardings=sharded)
    x = jax.device_put(np.linspace(-3.0, 3.0, 4096), sharded)
    y = np.asarray(f(x))
    assert "conditional" in f.lower(x).compile().as_text()  # the polynomial path, not libm's
    count = lambda d, k: d.get("/jax/compilation_cache/" + k, 0)
    print(json.dumps({"code": code, "devices": len(jax.devices()), "wall": time.perf_counter() - start,
                      "sincos_error": float(np.max(np.abs(y - (np.sin(x) + np.cos(2 * x))))),
                      "cli": {k: count(cli, k) for k in ("cache_hits", "cache_misses")},
                      "sincos": {k: count(events, k) - count(cli, k) for k in ("cache_hits", "cache_misses")}}))
""")


def _run(cache_root):
    environ = {k: v for k, v in os.environ.items()
               if k not in ("EMPOWERMENT_NO_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    environ["EMPOWERMENT_CACHE_DIR"] = str(cache_root)
    # Two host devices whatever the machine's cores: the sincos program is a sharded one.
    environ["XLA_FLAGS"] = f"{environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=2".strip()
    r = subprocess.run([sys.executable, "-c", _PROCESS], check=False, capture_output=True, text=True, timeout=300,
                       env=environ)
    assert r.returncode == 0, r.stderr
    *value, counts = r.stdout.strip().splitlines()
    return json.loads("\n".join(value))["value"], json.loads(counts), r.stderr


def _entries(cache_root):
    return sorted(p.name for p in cache_root.rglob("*-cache"))


def test_a_second_process_loads_every_program_and_a_corrupt_entry_is_one_note(tmp_path):
    value, first, err = _run(tmp_path)
    assert first["code"] == 0 and first["devices"] == 2 and first["sincos_error"] < 1e-15
    assert "compilation cache" not in err
    written = _entries(tmp_path)
    assert len(written) == first["cli"]["cache_misses"] + first["sincos"]["cache_misses"] > 0
    assert first["sincos"]["cache_misses"] >= 1  # the sharded sincos program is stored

    again, second, err = _run(tmp_path)
    assert again == value and "compilation cache" not in err
    # Everything the first process compiled is loaded: nothing compiled again, nothing new stored.
    assert second["cli"]["cache_misses"] == 0 and second["cli"]["cache_hits"] > 0
    assert second["sincos"] == {"cache_hits": first["sincos"]["cache_misses"], "cache_misses": 0}
    assert _entries(tmp_path) == written
    print(f"\nvalue + sincos process: first {first['wall']:.1f} s, second {second['wall']:.1f} s (cached)")

    for entry in tmp_path.rglob("*-cache"):  # garbage in every entry, written a minute ago
        entry.write_bytes(b"\x00\x00\x00\x01 not a compiled program")
        os.utime(entry, (entry.stat().st_mtime - 60,) * 2)
    third_value, third, err = _run(tmp_path)
    assert third_value == value and third["sincos_error"] < 1e-15
    notes = [line for line in err.splitlines() if line.strip()]
    assert len(notes) == 1 and "compilation cache" in notes[0] and "could not be read" in notes[0], err
    assert "Traceback" not in err and "Warning" not in err
    assert _entries(tmp_path) == written  # each bad entry removed and written again


def test_the_cli_turns_the_cache_on_unless_no_cache(monkeypatch):
    from empowerment.cli import main

    calls = []
    monkeypatch.setattr(compile_cache, "enable", lambda *a, **k: calls.append(k) or None)
    assert main(["systems", "--quiet"]) == 0
    assert len(calls) == 1 and callable(calls[0]["note"])
    assert main(["systems", "--quiet", "--no-cache"]) == 0
    assert len(calls) == 1  # --no-cache: not turned on at all


@pytest.mark.parametrize("word, off", [("1", True), ("yes", True), ("TRUE", True), ("0", False), ("", False),
                                       ("false", False), ("Off", False)])
def test_the_environment_turns_it_off(monkeypatch, tmp_path, word, off):
    monkeypatch.setenv("EMPOWERMENT_NO_CACHE", word)
    assert compile_cache.disabled() is off
    if off:
        notes = []
        assert compile_cache.enable(tmp_path / "cache", note=notes.append) is None
        assert not (tmp_path / "cache").exists() and notes == []  # silent, nothing written


def test_the_folder_is_the_users_cache_folder_one_per_version(monkeypatch, tmp_path):
    import jax

    monkeypatch.delenv("EMPOWERMENT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compile_cache.default_path() == tmp_path / "xdg" / "empowerment" / "jax"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert compile_cache.default_path() == tmp_path / "home" / ".cache" / "empowerment" / "jax"
    monkeypatch.setenv("EMPOWERMENT_CACHE_DIR", str(tmp_path / "mine"))
    assert compile_cache.default_path() == tmp_path / "mine"
    folder = compile_cache.cache_folder(tmp_path)
    assert folder.parent == tmp_path and not folder.exists()
    assert folder.name.startswith(f"empowerment-{compile_cache.__version__}-jax-{jax.__version__}-")


def _unusable(tmp_path, how):
    """A cache root whose versioned folder cannot be used, `how` it is refused."""
    root = tmp_path / "root"
    if how == "a file where the folder should be":
        root.write_text("not a folder")
    elif how == "no permission":
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            pytest.skip("root may write into a folder of mode 000")
        compile_cache.cache_folder(root).mkdir(parents=True)
        compile_cache.cache_folder(root).chmod(0o000)
    else:  # others may write into it: its programs would be run as they are
        compile_cache.cache_folder(root).mkdir(parents=True)
        compile_cache.cache_folder(root).chmod(0o777)
    return root


@pytest.mark.parametrize("how", ["a file where the folder should be", "no permission", "writable by others"])
def test_an_unusable_folder_is_one_note_and_no_cache(tmp_path, monkeypatch, how):
    monkeypatch.delenv("EMPOWERMENT_NO_CACHE", raising=False)  # the suite may run with the cache off
    root = _unusable(tmp_path, how)
    notes = []
    try:
        assert compile_cache.enable(root, note=notes.append) is None
    finally:
        if compile_cache.cache_folder(root).is_dir():
            compile_cache.cache_folder(root).chmod(0o700)
    assert len(notes) == 1 and notes[0].startswith("compilation cache off: cannot use ") and "\n" not in notes[0]


def test_an_entry_another_process_may_be_writing_is_compiled_without_a_note(tmp_path, monkeypatch):
    # JAX writes an entry in place: a process that reads it half written gets the same warning as
    # for a corrupt one. A fresh entry stays (its writer finishes it) and is no note; an old one
    # is removed (JAX then writes a good one) with one note per process.
    from empowerment.compile_cache import _WARNINGS, _on_warning

    fresh, old = (tmp_path / f"jit_{name}-{'0' * 64}-cache" for name in ("fresh", "old"))
    for entry in (fresh, old):
        entry.write_bytes(b"half")
    os.utime(old, (old.stat().st_mtime - 60,) * 2)
    notes = []
    monkeypatch.setitem(_WARNINGS, "note", notes.append)
    monkeypatch.setitem(_WARNINGS, "folder", tmp_path)
    monkeypatch.setitem(_WARNINGS, "told", False)
    warning = "Error reading persistent compilation cache entry for 'jit_{}': error: Error -5 while decompressing"
    _on_warning(UserWarning(warning.format("fresh")), UserWarning, "compiler.py", 1)
    assert fresh.exists() and notes == []
    for _ in range(2):
        _on_warning(UserWarning(warning.format("old")), UserWarning, "compiler.py", 1)
    assert not old.exists() and len(notes) == 1 and "could not be read" in notes[0]
