"""Shared test configuration: float64 everywhere (the tolerances in this suite assume it), and
a random nonlinear test system with an *independent* explicit linearization.

The explicit pieces here use only `jax.jacfwd` of the system's step and NumPy; they never call
the library's linearization, response or capacity code, so comparisons against them are
comparisons against an independent construction.
"""

import os
import shutil
import tempfile
import uuid
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
os.environ["EMPOWERMENT_UNROLL_STEPS"] = "1"
jax.config.update("jax_numpy_rank_promotion", "raise")  # implicit broadcasting hides shape bugs

# One compilation cache for this run of the suite, shared by both xdist workers and by the CLI
# and example subprocesses (they inherit EMPOWERMENT_CACHE_DIR, which the CLI's own cache reads):
# many tests compile the same programs (the pendulum's measures, episodes), and every module
# drops its compiled programs (`_release_compiled_programs`). It starts empty every run (a
# directory named after the run), so a run's time is a cold run's, and it is removed at the end.
# No result depends on it: an entry is the program compiled anew. EMPOWERMENT_NO_CACHE=1 runs the
# suite without any cache (the workers and every subprocess).
_RUN = os.environ.setdefault("EMPOWERMENT_TEST_RUN", uuid.uuid4().hex)  # set here, inherited by the workers
COMPILE_CACHE = Path(tempfile.gettempdir()) / f"empowerment-test-compile-cache-{_RUN}"
os.environ["EMPOWERMENT_CACHE_DIR"] = str(COMPILE_CACHE)
# The CLI's notes of what JAX prepares ("compiling ...") appear only when a compile outlasts 1 s,
# which depends on the machine's load: kept off here (and in the CLI subprocesses), so that the
# checks of a command's one-line errors do not pass or fail with the load. tests/test_progress.py
# checks the notes themselves.
os.environ["EMPOWERMENT_NO_PREPARING_NOTES"] = "1"

# Property tests draw the same examples every run (CI must not pass or fail by chance); a run
# with HYPOTHESIS_PROFILE=explore draws new ones, to look for inputs not yet found.
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile("ci", derandomize=True, database=None)
_hypothesis_settings.register_profile("explore", derandomize=False)
_hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import empowerment as emp  # noqa: E402
from empowerment import compile_cache, response  # noqa: E402

_CACHE_FOLDER = compile_cache.enable()  # the CLI's cache, in COMPILE_CACHE: what the CLI subprocesses use
if _CACHE_FOLDER is not None:  # the example scripts, which use JAX without the CLI, share its folder too
    os.environ["JAX_COMPILATION_CACHE_DIR"] = str(_CACHE_FOLDER)
    os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = str(compile_cache.MIN_COMPILE_TIME_SECS)

# One time step per scan iteration (EMPOWERMENT_UNROLL_STEPS, set before the package is imported,
# and inherited by the CLI and example subprocesses): the suite compiles hundreds of measures and
# gradients of a few states each, where unrolling only costs compile time (2-3× here); the shipped
# unroll gives the same numbers (test_response.py::test_unrolling_does_not_change_results).
SHIPPED_UNROLL = response.DEFAULT_UNROLL_STEPS

# Likewise one decision per scan iteration of a compiled episode, in this process (the library
# unrolls 4 for systems of at most 2 states, `Rule.episode_unroll`, which has no environment
# variable): the pendulum's episode compiles 2-3× faster and its numbers are the same to rounding
# (tests/test_control.py::test_pendulum_swings_up_and_balances_with_weak_torque runs the shipped
# unroll, `shipped_episode_unroll`, and finds the 30 s swing-up bit for bit the same; where two
# candidates score the same to rounding, as at rest exactly hanging, which one wins is rounding,
# as between any two compiled programs). Subprocesses (the CLI, examples) keep the shipped unroll.
from empowerment import rules as _rules  # noqa: E402

SHIPPED_EPISODE_UNROLL = _rules.Rule.episode_unroll  # fails loudly if the library renames it
_rules.Rule.episode_unroll = lambda self, state_dim: 1


@pytest.fixture
def shipped_episode_unroll(monkeypatch):
    """The library's own `Rule.episode_unroll` for one test (its compiled episodes). JAX's
    in-memory caches are dropped on entry and exit: the unroll is no part of their keys, so a
    program compiled at the other unroll must not be reused (the run's on-disk cache keys on the
    program itself, which the unroll changes)."""
    jax.clear_caches()
    monkeypatch.setattr(_rules.Rule, "episode_unroll", SHIPPED_EPISODE_UNROLL)
    yield
    jax.clear_caches()


def _nl_drift(x, p):
    return -0.6 * x + 0.8 * jnp.tanh(p["M1"] @ x) + 0.3 * jnp.sin(p["M2"] @ x + p["c"])


def _nl_gain(x, p):
    return jnp.array([
        [1.0 + 0.3 * jnp.sin(x[0]), 0.2 * x[1]],
        [0.1 * x[2], 0.8 + 0.2 * jnp.cos(x[1])],
        [0.4, 0.5 * jnp.tanh(x[0])],
    ])


def _nl_noise_gain(x, p):  # h ≠ g, noise_dim 2
    return jnp.array([
        [0.5, 0.1 * x[2]],
        [0.2 * jnp.cos(x[0]), 0.0],
        [0.0, 0.7 + 0.1 * x[1] ** 2],
    ])


def make_nonlinear_system(seed=0, noise_gain=True, observation=None):
    """d_x = 3, d_a = 2, tanh/sin couplings, state-dependent gain, optional h ≠ g (d_w = 2)."""
    rng = np.random.default_rng(seed)
    params = {"M1": jnp.asarray(rng.normal(size=(3, 3))), "M2": jnp.asarray(rng.normal(size=(3, 3))),
              "c": jnp.asarray(rng.normal(size=3))}
    return emp.ControlSystem(drift=_nl_drift, gain=_nl_gain, params=params, state_dim=3, action_dim=2,
                             noise_gain=_nl_noise_gain if noise_gain else None, observation=observation)


def explicit_linearization(dsys, x0, T):
    """Own linearization: nominal states and A_k, ∂step/∂a/√dt, ∂step/∂w/√dt by jax.jacfwd."""
    f = lambda x, a, w: dsys.step(x, a, w, dsys.params)  # noqa: E731
    za, zw = jnp.zeros(dsys.action_dim), jnp.zeros(dsys.noise_dim)
    one = jax.jit(lambda x: (f(x, za, zw), jax.jacfwd(f, argnums=(0, 1, 2))(x, za, zw)))  # one compile
    x = jnp.asarray(x0, dtype=float)
    xs, As, Bs, Ws = [np.asarray(x)], [], [], []
    s = 1.0 / np.sqrt(dsys.dt)
    for _ in range(T):
        x, (A, B, W) = one(x)
        As.append(np.asarray(A))
        Bs.append(np.asarray(B) * s)
        Ws.append(np.asarray(W) * s)
        xs.append(np.asarray(x))
    return np.array(xs), np.array(As), np.array(Bs), np.array(Ws)


def explicit_channel(As, Bs, Ws, T_e, T_a, delta_T, C, R, Q):
    """Own big matrices in forward time order: F (obs × actions) and the noise covariance Σ.

    y_s = C δx_s + v_s for s = T_a+ΔT..T_e, δx_s = Σ_{r<min(s,T_a)} Φ(s,r+1) B̃_r ã_r
    + Σ_{k<s} Φ(s,k+1) W̃_k w̃_k, w̃_k ~ N(0, Q), v_s ~ N(0, R)."""
    d, da = Bs.shape[1], Bs.shape[2]
    dw = Ws.shape[2]
    C = np.asarray(C, dtype=float)
    dy = C.shape[0]

    def Phi(s, r):
        out = np.eye(d)
        for k in range(r, s):
            out = As[k] @ out
        return out

    obs = list(range(T_a + delta_T, T_e + 1))
    F = np.zeros((dy * len(obs), da * T_a))
    Psi = np.zeros((dy * len(obs), dw * T_e))
    for i, s in enumerate(obs):
        for r in range(min(s, T_a)):
            F[dy * i:dy * (i + 1), da * r:da * (r + 1)] = C @ Phi(s, r + 1) @ Bs[r]
        for k in range(s):
            Psi[dy * i:dy * (i + 1), dw * k:dw * (k + 1)] = C @ Phi(s, k + 1) @ Ws[k]
    Sigma = np.kron(np.eye(len(obs)), R)
    if Q is not None:
        Sigma = Sigma + Psi @ np.kron(np.eye(T_e), Q) @ Psi.T
    return F, Sigma


def explicit_gains(F, Sigma):
    """Squared singular values of L⁻¹F, Σ = LLᵀ, largest first."""
    L = np.linalg.cholesky(Sigma)
    Fw = np.linalg.solve(L, F)
    return np.linalg.svd(Fw, compute_uv=False) ** 2


@pytest.fixture(scope="session")
def nl_system():
    return make_nonlinear_system()


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's compiled programs after each test module.

    Every compiled XLA CPU program keeps its own memory mappings; the whole suite compiles
    thousands, and one process with all of them alive came near the kernel's limit of
    memory mappings (vm.max_map_count = 65530 here): XLA then crashed while compiling, at the
    same test every run. Modules do not share compiled programs, so clearing costs little."""
    yield
    jax.clear_caches()
    import gc

    gc.collect()


def pytest_unconfigure(config):
    """Remove this run's compilation cache (once, in the controlling process)."""
    if not hasattr(config, "workerinput"):
        shutil.rmtree(COMPILE_CACHE, ignore_errors=True)
