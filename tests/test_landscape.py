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


def test_use_cpu_cores_gives_that_many_devices_only_before_jax_starts():
    # In a fresh process: asked before the first operation, JAX then has 3 host devices; asked
    # again after it started, it says no and the devices stay as they were.
    import subprocess
    import sys

    code = ("import empowerment as emp, jax; a = emp.use_cpu_cores(3); n = jax.local_device_count(); "
            "b = emp.use_cpu_cores(5); print(a, n, b, jax.local_device_count())")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.stdout.split() == ["True", "3", "False", "3"], out.stderr


@pytest.mark.parametrize("chunk", [0, -3, 2.5])
def test_a_chunk_size_that_is_not_a_positive_integer_is_refused(chunk):
    from empowerment.experiments.landscape_files import compute_landscape

    with pytest.raises(emp.EmpowermentError, match="chunk_size"):
        compute_landscape(emp.systems.pendulum(), emp.MeasureSpec(dt=0.1), grid=(3, 3), chunk_size=chunk)
    with pytest.raises(emp.EmpowermentError, match="chunk_size"):
        emp.landscape(lambda x: x @ x, np.zeros((4, 2)), chunk_size=chunk)
