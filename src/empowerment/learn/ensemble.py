r"""The probabilistic MLP ensemble (`fit`): M networks, each $(x, a) \mapsto (\mu, \log
\sigma^2)$ of the standardized increment, trained together in one compiled loop.

Each member sees its own bootstrap resample of the transitions (minibatches drawn from it)
and starts from its own initialization; all are trained by Adam on the Gaussian negative
log-likelihood $\tfrac12 \sum_i [(\hat\Delta_i - \mu_i)^2 / \sigma_i^2 + \log \sigma_i^2]$,
with the log-variance held in [`LOG_VAR_MIN`, `LOG_VAR_MAX`] by soft bounds. The members are
one stacked Equinox module (`eqx.filter_vmap`), so a training step is one program for all of
them. Needs the `learn` extra (Equinox, Optax).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import EmpowermentError, positive_float, step_count
from .._checks import seed as check_seed
from ._system import as_system, data_settings
from .data import Transitions
from .models import LOG_VAR_MAX, LOG_VAR_MIN, LearnedModel


def _libraries():
    try:
        import equinox as eqx
        import optax
    except ImportError as exc:
        raise EmpowermentError(f"fit needs the learn extra ({exc.name} is missing): "
                               "pip install 'empowerment[learn]'") from None
    return eqx, optax


def _norm(data: Transitions) -> dict:
    """The standardization: mean and spread of the states, actions and increments."""
    delta = data.next_states - data.states

    def spread(v):
        s = v.std(axis=0)
        return np.where(s > 0, s, 1.0)  # a constant input or increment stays as it is

    return {k: jnp.asarray(v) for k, v in {
        "x_mean": data.states.mean(0), "x_std": spread(data.states), "a_mean": data.actions.mean(0),
        "a_std": spread(data.actions), "d_mean": delta.mean(0), "d_std": spread(delta)}.items()}


def _soft_log_var(raw):
    raw = LOG_VAR_MAX - jax.nn.softplus(LOG_VAR_MAX - raw)
    return LOG_VAR_MIN + jax.nn.softplus(raw - LOG_VAR_MIN)


def _features(norm, x, a, angles: tuple[int, ...]):
    """The network's input: the standardized state and action, an angle as its sine and cosine
    instead (the model is then periodic in it: θ past π is −π's neighbour, not an extrapolation)."""
    z = (x - norm["x_mean"]) / norm["x_std"]
    parts = [(a - norm["a_mean"]) / norm["a_std"]]
    if angles:
        keep = [i for i in range(x.shape[0]) if i not in angles]
        theta = x[jnp.asarray(angles)]
        parts += [z[jnp.asarray(keep, dtype=int)], jnp.sin(theta), jnp.cos(theta)]
    else:
        parts.append(z)
    return jnp.concatenate(parts)


def _predict(net, norm, x, a, angles: tuple[int, ...] = ()):
    """(μ, σ) of the increment [state units] from one network."""
    z = _features(norm, x, a, angles)
    out = net(z)
    d = x.shape[0]
    mu = norm["d_mean"] + norm["d_std"] * out[:d]
    return mu, norm["d_std"] * jnp.exp(0.5 * _soft_log_var(out[d:]))


def _steps(static, eqx, angles):
    def member_step(x, a, w, params):
        mu, sigma = _predict(eqx.combine(params["net"], static), params["norm"], x, a, angles)
        return x + mu + params["sqrt_dt"] * sigma * w

    def mean_step(x, a, w, params):
        mu, sigma = jax.vmap(lambda p: _predict(eqx.combine(p, static), params["norm"], x, a, angles))(params["net"])
        return x + mu.mean(0) + params["sqrt_dt"] * jnp.sqrt(jnp.mean(sigma**2, axis=0)) * w

    return member_step, mean_step


def _train(nets, norm, data: Transitions, *, steps, batch, learning_rate, key, angles, eqx, optax):
    """The stacked networks after `steps` Adam steps on minibatches of each one's resample."""
    x, a, y = (jnp.asarray(v) for v in (data.states, data.actions, data.next_states))
    members = jax.tree_util.tree_leaves(eqx.filter(nets, eqx.is_array))[0].shape[0]
    kb, kr = jax.random.split(key)
    resample = jax.random.randint(kb, (members, data.size), 0, data.size)  # each member's bootstrap
    params, static = eqx.partition(nets, eqx.is_array)
    schedule = optax.cosine_decay_schedule(learning_rate, steps, alpha=0.05)
    opt = optax.adam(schedule)

    def nll(p, idx):
        net = eqx.combine(p, static)

        def one(i):
            mu, sigma = _predict(net, norm, x[i], a[i], angles)
            r = (y[i] - x[i] - mu) / sigma
            return 0.5 * jnp.sum(r**2) + jnp.sum(jnp.log(sigma / norm["d_std"]))
        return jnp.mean(jax.vmap(one)(idx))

    def loss(p, idx):  # the members' losses summed: each member's gradient is its own
        return jnp.sum(jax.vmap(nll)(p, idx))

    def body(carry, k):
        p, state = carry
        pick = jax.random.randint(k, (members, batch), 0, data.size)
        idx = jnp.take_along_axis(resample, pick, axis=1)
        value, grads = jax.value_and_grad(loss)(p, idx)
        updates, state = opt.update(grads, state, p)
        return (optax.apply_updates(p, updates), state), value

    run = jax.jit(lambda p, s, ks: jax.lax.scan(body, (p, s), ks))
    (params, _), losses = run(params, opt.init(params), jax.random.split(kr, steps))
    return eqx.combine(params, static), np.asarray(losses)


def fit(transitions: Transitions, *, members: int = 5, hidden: int = 64, depth: int = 2, steps: int = 3000,
        batch: int = 256, learning_rate: float = 3e-3, angles: tuple[int, ...] = (), seed: int = 0,
        name: str = "learned") -> LearnedModel:
    r"""A probabilistic ensemble of M MLPs fitted to the transitions (see the module).

    **Arguments:**

    - `transitions`: the data (`Transitions.of`, `collect`).
    - `members`: M, the ensemble's size (≥ 2 for an interval; default 5).
    - `hidden`, `depth`: each network's width and number of hidden layers (default 64, 2;
      SiLU activations, smooth so that the step's Jacobians are).
    - `steps`, `batch`: Adam steps and the minibatch per member (default 3000, 256).
    - `learning_rate`: Adam's initial rate, decayed by a cosine to 5 % (default 3·10⁻³).
    - `angles`: indices of state components that are angles [rad] (e.g. `system.task.angles`):
      the networks see their sine and cosine in their place, so the model is periodic in
      them (default none).
    - `seed`: seeds the initializations, the resamples and the minibatches.
    - `name`: the system's name.

    **Returns:** the `LearnedModel` (family "mlp-ensemble"); its `report` adds the final
    loss (the members' mean negative log-likelihood per transition, standardized units)."""
    eqx, optax = _libraries()
    start = time.perf_counter()
    members = step_count("members", members, minimum=1)
    hidden, depth = step_count("hidden", hidden, minimum=1), step_count("depth", depth, minimum=1)
    steps, batch = step_count("steps", steps, minimum=1), step_count("batch", batch, minimum=1)
    learning_rate = positive_float("learning_rate", learning_rate)
    k_init, k_train = jax.random.split(jax.random.PRNGKey(check_seed("seed", seed)))
    angles = _angle_indices(angles, transitions.state_dim)
    settings = data_settings(transitions, name, members=members, hidden=hidden, depth=depth, angles=list(angles))
    nets, norm = _networks(settings, k_init, eqx), _norm(transitions)
    nets, losses = _train(nets, norm, transitions, steps=steps, batch=batch, learning_rate=learning_rate,
                          key=k_train, angles=angles, eqx=eqx, optax=optax)
    system, systems = _assemble(nets, norm, settings, eqx)
    report = _report(system, transitions, members, time.perf_counter() - start, losses)
    return LearnedModel(system, systems, "mlp-ensemble", report, settings)


def _networks(settings: dict, key, eqx):
    """The M networks, stacked (one Equinox module whose arrays lead with the member axis)."""
    d_x, angles = settings["state_dim"], settings["angles"]
    d_in = d_x + settings["action_dim"] + len(angles)  # an angle enters as its sine and cosine

    def make(k):
        return eqx.nn.MLP(d_in, 2 * d_x, settings["hidden"], settings["depth"], activation=jax.nn.silu, key=k)

    return eqx.filter_vmap(make)(jax.random.split(key, settings["members"]))


def _assemble(nets, norm, settings: dict, eqx):
    """(the mean model, the members) as `DiscreteSystem`s."""
    params, static = eqx.partition(nets, eqx.is_array)
    member_step, mean_step = _steps(static, eqx, tuple(settings["angles"]))
    sqrt_dt = jnp.sqrt(settings["dt"])

    def one(i):
        return jax.tree_util.tree_map(lambda v: v[i], params)

    members = tuple(as_system(member_step, {"net": one(i), "norm": norm, "sqrt_dt": sqrt_dt}, settings)
                    for i in range(settings["members"]))
    return as_system(mean_step, {"net": params, "norm": norm, "sqrt_dt": sqrt_dt}, settings), members


def ensemble_skeleton(settings: dict) -> LearnedModel:
    """An ensemble of the settings' structure, its parameters arbitrary (for `learn.load` to fill)."""
    eqx, _ = _libraries()
    d_x, d_a = settings["state_dim"], settings["action_dim"]
    norm = {k: jnp.zeros(d) for k, d in (("x_mean", d_x), ("x_std", d_x), ("a_mean", d_a), ("a_std", d_a),
                                         ("d_mean", d_x), ("d_std", d_x))}
    system, members = _assemble(_networks(settings, jax.random.PRNGKey(0), eqx), norm, settings, eqx)
    return LearnedModel(system, members, "mlp-ensemble", {}, settings)


def _angle_indices(angles, state_dim: int) -> tuple[int, ...]:
    idx = tuple(int(i) for i in angles)
    if len(set(idx)) != len(idx) or any(not 0 <= i < state_dim for i in idx):
        raise EmpowermentError(f"angles must be distinct state indices in [0, {state_dim}), got {tuple(angles)}")
    return idx


def _report(system, data: Transitions, members: int, seconds: float, losses) -> dict:
    x, a = jnp.asarray(data.states), jnp.asarray(data.actions)
    zero = jnp.zeros(data.state_dim)
    mean = jax.jit(jax.vmap(lambda xi, ai: system.step(xi, ai, zero, system.params)))(x, a)
    rms = np.sqrt(np.mean((np.asarray(mean) - data.next_states) ** 2, axis=0))
    # The learned noise's variance per step: the step's response to w is sqrt(dt)·σ per unit w.
    sens = jax.jit(jax.vmap(lambda xi, ai: jax.jacfwd(lambda w: system.step(xi, ai, w, system.params))(zero)))(x, a)
    var = np.mean(np.sum(np.asarray(sens) ** 2, axis=2), axis=0) / data.dt
    if not (np.all(np.isfinite(rms)) and np.all(np.isfinite(var))):
        raise EmpowermentError("the fit diverged (a non-finite prediction); lower learning_rate")
    return {"transitions": data.size, "members": members, "fit_s": seconds, "rms_error": rms.tolist(),
            "noise_variance": var.tolist(), "final_loss": float(np.mean(losses[-50:]) / members)}
