"""A learned model on disk: `save(model, folder)` and `load(folder)`.

The folder holds `model.json` (the family, how it was fitted, the fit's report, the library's
version, a format number) and `model.npz` (every parameter array of the model and of each
member, in the order of their pytrees). `load` rebuilds the model's structure from
`model.json` and fills it with the arrays, so a loaded model computes exactly what the saved
one did (the same float64 numbers). Each file is written to a temporary name and renamed, so
an interrupted save leaves the old file or none, never half of one.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import jax
import numpy as np

from .._checks import EmpowermentError
from .._version import __version__
from .models import LearnedModel

#: The layout of the two files; a folder of another format is refused.
FORMAT = 1
FILES = ("model.json", "model.npz")


def _write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def save(model: LearnedModel, folder: str | os.PathLike) -> list[Path]:
    """Write `model` into `folder` (created if missing; its two files replaced).

    **Arguments:**

    - `model`: a `LearnedModel` (`fit`, `fit_linear`).
    - `folder`: where to write.

    **Returns:** the paths written, `model.json` and `model.npz`."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    trees = [model.system.params] + [m.params for m in model.members]
    arrays = {f"t{i}_{j}": np.asarray(leaf) for i, tree in enumerate(trees)
              for j, leaf in enumerate(jax.tree_util.tree_leaves(tree))}
    meta = {"format": FORMAT, "library_version": __version__, "family": model.family, "settings": model.settings,
            "members": len(model.members), "report": model.report}
    def write_arrays(path: Path) -> None:
        with open(path, "wb") as f:  # a file, not a name: np.savez would add ".npz" to the temporary's
            np.savez(f, **arrays)

    _write(out / "model.npz", write_arrays)
    _write(out / "model.json", lambda p: p.write_text(json.dumps(meta, indent=2)))
    return [out / name for name in FILES]


def load(folder: str | os.PathLike) -> LearnedModel:
    """The model `save` wrote into `folder`.

    **Arguments:**

    - `folder`: a folder with `model.json` and `model.npz`.

    **Returns:** the `LearnedModel`."""
    where = Path(folder)
    missing = [n for n in FILES if not (where / n).is_file()]
    if missing:
        raise EmpowermentError(f"{where} holds no learned model: {', '.join(missing)} missing (write one with "
                               "empowerment.learn.save)")
    try:
        meta = json.loads((where / "model.json").read_text())
        arrays = dict(np.load(where / "model.npz"))
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # a truncated or foreign file
        raise EmpowermentError(f"cannot read the learned model in {where}: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise EmpowermentError(f"{where / 'model.json'} is not a learned model of format {FORMAT}")
    skeleton = _skeleton(meta)
    trees = [skeleton.system.params] + [m.params for m in skeleton.members]
    filled = []
    for i, tree in enumerate(trees):
        leaves, treedef = jax.tree_util.tree_flatten(tree)
        try:
            new = [np.asarray(arrays[f"t{i}_{j}"]).reshape(np.shape(leaf)) for j, leaf in enumerate(leaves)]
        except (KeyError, ValueError):
            raise EmpowermentError(f"{where / 'model.npz'} does not match {where / 'model.json'}") from None
        filled.append(jax.tree_util.tree_unflatten(treedef, [jax.numpy.asarray(v) for v in new]))
    system = skeleton.system.replace(params=filled[0])
    members = tuple(m.replace(params=p) for m, p in zip(skeleton.members, filled[1:]))
    return LearnedModel(system, members, meta["family"], meta.get("report", {}), meta["settings"])


def _skeleton(meta: dict) -> LearnedModel:
    """A model of the saved structure, parameters arbitrary (to be filled)."""
    if meta.get("family") == "linear":
        from .models import linear_skeleton

        return linear_skeleton(meta["settings"], int(meta["members"]))
    if meta.get("family") == "mlp-ensemble":
        from .ensemble import ensemble_skeleton

        return ensemble_skeleton(meta["settings"])
    raise EmpowermentError(f"unknown model family {meta.get('family')!r} in model.json")
