"""What both model families share: a fitted step as a `DiscreteSystem`, and the settings (the
data's dimensions, step and bound, the family's arguments) a saved model is rebuilt from."""

from __future__ import annotations

from ..systems import DiscreteSystem
from .data import Transitions


def as_system(step, params, settings: dict) -> DiscreteSystem:
    """The fitted `step(x, a, w, params)` as a `DiscreteSystem` of the settings' dimensions and
    step, with d_w = d_x (the learned noise acts on every state component)."""
    return DiscreteSystem(step, params, settings["state_dim"], settings["action_dim"], settings["dt"],
                          settings["state_dim"], integrator="learned", action_bound=settings["action_bound"],
                          name=settings["name"])


def data_settings(data: Transitions, name: str, **family) -> dict:
    """The data's d_x, d_a, Δt and bound, the name, and the family's own arguments."""
    return {"state_dim": data.state_dim, "action_dim": data.action_dim, "dt": data.dt,
            "action_bound": data.action_bound, "name": name, **family}
