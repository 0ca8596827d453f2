"""Batch evaluation (`landscape`, `state_grid`, `use_cpu_cores`) against one-state evaluation."""

import os

import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp


def test_landscape_equals_one_state_calls():
    pend = emp.discretize(emp.systems.pendulum(), 0.02)
    fn = lambda x: emp.empowerment(pend, x, T_e=10, power=1.5, process_noise=0.2)  # noqa: E731
    grid = emp.state_grid({0: np.linspace(-np.pi, np.pi, 3), 1: np.array([-1.0, 0.0, 2.0, 4.0])}, [0.0, 0.0])
    assert grid.shape == (3, 4, 2)
    assert grid[2, 1].tolist() == [np.pi, 0.0]
    out = emp.landscape(fn, grid, chunk_size=5)  # several chunks, the last one partial
    ref = np.array([[float(fn(jnp.asarray(grid[i, j]))) for j in range(4)] for i in range(3)])
    np.testing.assert_allclose(out, ref, rtol=1e-12)  # same computation batched: round-off only


@pytest.mark.parametrize("n", [1, 7])
def test_use_cpu_cores_honours_n(monkeypatch, n):
    # An explicit n is used as given (the flag is only read when JAX starts, so this is safe).
    from jax._src import xla_bridge

    monkeypatch.delenv("XLA_FLAGS", raising=False)
    monkeypatch.setattr(xla_bridge, "backends_are_initialized", lambda: False)
    assert emp.use_cpu_cores(n) is True
    assert os.environ["XLA_FLAGS"].split() == [f"--xla_force_host_platform_device_count={n}"]
