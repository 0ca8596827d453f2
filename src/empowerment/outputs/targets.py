"""An output folder's targets and its run manifest: results are never silently overwritten.

`check_targets` refuses existing targets unless `force=True`; `begin_outputs` records in the
folder (`MANIFEST`) which run is writing it (its `run_key`) and the sha256 of each file it
finished, so a rerun of the same run (same key) completes the outputs an interrupted one left,
without `force`; the manifest is removed when the run completes (`OutputSet.finish`).
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path
from typing import Iterable, Sequence

from .._checks import EmpowermentError
from ._common import failure_reason
from .atomic import write_json
from .keys import file_sha256

#: The record of an unfinished run's outputs (removed when the run completes).
MANIFEST = ".empowerment-run.json"


class OutputExistsError(EmpowermentError):
    """A target file exists and `--force` was not given."""


def ensure_folder(out_dir) -> Path:
    """Create `out_dir` (a usable, writable folder) and return it as a Path."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"--out {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EmpowermentError(f"--out {out} cannot be created: {failure_reason(exc)}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise EmpowermentError(f"--out {out} is not writable")
    return out


def _read_manifest(out: Path) -> dict | None:
    try:
        m = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or not isinstance(m.get("key"), str):
        return None
    if not isinstance(m.get("files"), dict):
        m["files"] = {}
    if not isinstance(m.get("names"), list):
        m["names"] = []
    return m


def check_targets(out_dir, names: Iterable[str], force: bool = False, *, key: str | None = None) -> Path:
    """Create `out_dir` and make sure none of `names` exists in it (unless `force`).

    With `key` (see `run_key`): files that an unfinished run with the same key left (its
    `MANIFEST` is still in the folder) are this run's own and may be completed; files from
    other settings are still refused."""
    out = ensure_folder(out_dir)
    names = list(names)
    existing = [n for n in names if (out / n).exists()]
    manifest = _read_manifest(out) if existing else None
    if key is not None and manifest is not None and manifest["key"] == key:
        own = set(manifest["names"])
        existing = [n for n in existing if n not in own]
    if existing and not force:
        other = (" (left by an unfinished run with other settings or inputs)"
                 if key is not None and manifest is not None and manifest["key"] != key else "")
        raise OutputExistsError(f"{', '.join(str(out / n) for n in existing)} already exist(s){other}; "
                                "give --force to overwrite")
    return out


class OutputSet:
    """One run's outputs in one folder, recorded in `MANIFEST` while they are written.

    `start()` before the first file is written (writes the manifest: from then on a rerun with
    the same key may complete the set); `recorded(name)`: this run (or an interrupted run with
    the same key) finished that file and it is unchanged (sha256); `record(path)` after
    writing a file; `finish()` when all are written (removes the manifest)."""

    def __init__(self, out: Path, names: Sequence[str], key: str, files: dict | None = None):
        self.out, self.names, self.key = out, list(names), key
        self.files = dict(files or {})
        self.started = False

    def start(self) -> None:
        write_json(self.out / MANIFEST, {"key": self.key, "names": self.names, "files": self.files,
                                         "pid": os.getpid(), "updated": time.strftime("%Y-%m-%d %H:%M:%S")})
        self.started = True

    def recorded(self, name: str) -> bool:
        sha = self.files.get(name)
        path = self.out / name
        if sha is None or not path.is_file():
            return False
        try:
            return file_sha256(path) == sha
        except EmpowermentError:
            return False

    def record(self, *paths) -> None:
        for p in paths:
            p = Path(p)
            self.files[p.name] = file_sha256(p)
        self.start()

    def finish(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.out / MANIFEST)


def begin_outputs(out_dir, names: Sequence[str], *, key: str, force: bool = False, start: bool = True) -> OutputSet:
    """`check_targets(out_dir, names, force, key=key)`, then (with `start`, else at the
    returned set's `start()`) record in `out_dir/MANIFEST` that a run with `key` is writing
    `names`. Call it holding `output_lock(out_dir)`."""
    out = check_targets(out_dir, names, force, key=key)
    previous = _read_manifest(out)
    files = previous["files"] if previous is not None and previous["key"] == key and not force else {}
    files = {k: v for k, v in files.items() if k in names}
    outs = OutputSet(out, names, key, files)
    if start:
        outs.start()
    return outs
