"""An output folder's targets and its run manifest: results are never silently overwritten.

`check_targets` refuses existing targets unless `force=True`; `begin_outputs` records in the
folder which run is writing it (its `run_key`) and the sha256 of each file it finished, so a
rerun of the same run (same key) completes the outputs an interrupted one left, without
`force`; the manifest is removed when the run completes (`OutputSet.finish`).

Every output set (the names one command writes, e.g. a landscape's or an episode's files) has
its own manifest, `manifest_name(names)`: a command reads and removes only its own, never
another command's record in the same folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import time
from pathlib import Path
from typing import Iterable, Sequence

from .._checks import EmpowermentError
from ._common import failure_reason, path_problem
from .atomic import write_json
from .keys import file_sha256

#: How every manifest's name starts (the record of an unfinished run's outputs, removed when
#: the run completes); one output set's is `manifest_name(names)`.
MANIFEST = ".empowerment-run"


def manifest_name(names: Iterable[str]) -> str:
    """The manifest of the output set `names`: `MANIFEST.<stem>-<digest>.json`, the stem the
    names share (`landscape` for landscape.nc, .png, .pdf; `outputs` if they share none) and
    the first 12 hex digits of the sha256 of the sorted names, so sets of other names never
    share a manifest."""
    names = sorted(set(names))
    stems = {n.split(".", 1)[0] for n in names}
    stem = stems.pop() if len(stems) == 1 else "outputs"
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,40}", stem):
        stem = "outputs"
    digest = hashlib.sha256("\0".join(names).encode("utf-8", "surrogateescape")).hexdigest()[:12]
    return f"{MANIFEST}.{stem}-{digest}.json"


class OutputExistsError(EmpowermentError):
    """A target file exists and `--force` was not given."""


def ensure_folder(out_dir) -> Path:
    """Create `out_dir` (a usable, writable folder) and return it as a Path. A dangling symlink
    or a symlink loop on the way is refused by name (`EmpowermentError`), not created through."""
    out = Path(out_dir)
    problem = None if out.is_dir() else path_problem(out)
    if problem is not None:
        where, what = problem
        raise EmpowermentError(f"--out {out}{'' if where == out else f': {where}'} is {what}; remove the link or "
                               "give another folder")
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"--out {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EmpowermentError(f"--out {out} cannot be created: {failure_reason(exc)}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise EmpowermentError(f"--out {out} is not writable")
    return out


def _read_manifest(out: Path, names: Iterable[str]) -> dict | None:
    """The manifest of the output set `names` in `out`, None if there is none (or not one)."""
    try:
        m = json.loads((out / manifest_name(names)).read_text(encoding="utf-8"))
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

    With `key` (see `run_key`): files that an unfinished run with the same key left (the
    manifest of `names` is still in the folder) are this run's own and may be completed; files
    from other settings are still refused."""
    out = ensure_folder(out_dir)
    names = list(names)
    existing = [n for n in names if (out / n).exists()]
    manifest = _read_manifest(out, names) if existing else None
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
    """One run's outputs in one folder, recorded in their manifest (`manifest_name(names)`,
    `self.manifest`) while they are written.

    `start()` before the first file is written (writes the manifest: from then on a rerun with
    the same key may complete the set); `recorded(name)`: this run (or an interrupted run with
    the same key) finished that file and it is unchanged (sha256); `record(path)` after
    writing a file; `finish()` when all are written (removes the manifest)."""

    def __init__(self, out: Path, names: Sequence[str], key: str, files: dict | None = None):
        self.out, self.names, self.key = out, list(names), key
        self.files = dict(files or {})
        self.manifest = out / manifest_name(self.names)
        self.started = False

    def start(self) -> None:
        write_json(self.manifest, {"key": self.key, "names": self.names, "files": self.files,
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
            os.remove(self.manifest)


def begin_outputs(out_dir, names: Sequence[str], *, key: str, force: bool = False, start: bool = True) -> OutputSet:
    """`check_targets(out_dir, names, force, key=key)`, then (with `start`, else at the
    returned set's `start()`) record in `out_dir/MANIFEST` that a run with `key` is writing
    `names` (in the set's own manifest, `manifest_name(names)`). Call it holding
    `output_lock(out_dir)`."""
    out = check_targets(out_dir, names, force, key=key)
    previous = _read_manifest(out, names)
    files = previous["files"] if previous is not None and previous["key"] == key and not force else {}
    files = {k: v for k, v in files.items() if k in names}
    outs = OutputSet(out, names, key, files)
    if start:
        outs.start()
    return outs
