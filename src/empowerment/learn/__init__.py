r"""Empowerment from data: models of one step learned from transitions $(x, a, x')$.

A robot, a recorded experiment or an RL environment gives transitions, not equations. A model
fitted here is a `DiscreteSystem`, so every measure, landscape, controller, stability
analysis and validation of the library applies to it unchanged, and an ensemble's members
give each measure an interval.

* `Transitions` — the data, checked once; `collect` draws it from a JAX model.
* `fit` — a probabilistic ensemble of MLPs (Equinox + Optax; the `learn` extra).
* `fit_linear` — least squares, exact for a linear system.
* `LearnedModel` — the model (`system`), its `members`, `values` and `interval` of a measure.
* `save`, `load` — a model in a folder (`model.json`, `model.npz`).
"""

from .data import Transitions, collect
from .ensemble import fit
from .models import LearnedModel, fit_linear
from .store import load, save

__all__ = ["LearnedModel", "Transitions", "collect", "fit", "fit_linear", "load", "save"]
