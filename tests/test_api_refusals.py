"""The Python API refuses numbers that make nonsense, by name, on concrete input (issue 23).

Under `jit` the checks cannot run (the values are tracers): the jitted path still works and
gives the same value, and a non-finite gain gives NaN, never a plausible number.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp

NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("gains, power, needle", [
    ([1.0, -1.0], 1.0, "gains must be >= 0"),
    ([NAN, 1.0], 1.0, "gains must be finite"),
    ([1.0, INF], 1.0, "gains must be finite"),
    ([1.0], -1.0, "power must be a non-negative finite number"),
    ([1.0], NAN, "power must be a non-negative finite number"),
    ([1.0], INF, "power must be a non-negative finite number"),
])
def test_water_filling_refuses_by_name(gains, power, needle):
    with pytest.raises(emp.EmpowermentError, match=needle):
        emp.water_filling(jnp.asarray(gains), power)
    with pytest.raises(emp.EmpowermentError, match=needle.split(" must")[0]):
        emp.capacity_from_gains(gains, power)  # a plain list too


def test_capacity_from_gains_refuses_an_infinite_gain():
    with pytest.raises(emp.EmpowermentError, match="gains must be finite"):
        emp.capacity_from_gains(jnp.array([INF]), 1.0)


def test_a_rounding_size_negative_gain_counts_as_zero():
    # eigvalsh of a PSD matrix may give -1e-17 for a zero eigenvalue: not refused, never active.
    wf = emp.water_filling(jnp.array([4.0, -1e-17]), 1.0)
    assert float(wf.capacity) == pytest.approx(0.5 * np.log(5.0), rel=1e-14) and int(wf.active) == 1


def test_jitted_water_filling_runs_unchecked_and_equals_the_eager_value():
    g, P = jnp.array([4.0, 0.25, 1.0]), 1.5
    jitted = jax.jit(emp.capacity_from_gains)
    assert float(jitted(g, P)) == pytest.approx(float(emp.capacity_from_gains(g, P)), rel=1e-14)
    # What the docstring says of tracers: a NaN or inf gain gives NaN, a negative one counts as 0.
    assert np.isnan(float(jitted(jnp.array([NAN, 1.0]), P)))
    assert np.isnan(float(jitted(jnp.array([INF]), P)))
    assert float(jitted(jnp.array([1.0, -1.0]), P)) == pytest.approx(float(emp.capacity_from_gains([1.0], P)))
    # The gradient (tracers) is unchanged too.
    dP = jax.grad(lambda p: emp.capacity_from_gains(g, p))(P)
    assert np.isfinite(float(dP)) and float(dP) > 0


@pytest.mark.parametrize("F, N, needle", [
    ([[NAN]], np.eye(1), "F must be finite"),
    ([[1.0], [INF]], np.eye(2), "F must be finite"),
    ([[1.0]], [[NAN]], "noise_cov must be a finite symmetric matrix"),
    ([[1.0]], [[-1.0]], "noise_cov must be positive semi-definite"),
    ([[1.0, 0.0], [0.0, 1.0]], np.zeros((2, 2)), "noise_cov is singular"),
])
def test_whitened_gains_refuses_by_name(F, N, needle):
    with pytest.raises(emp.EmpowermentError, match=needle):
        emp.whitened_gains(jnp.asarray(F), jnp.asarray(N))


def test_jitted_whitened_gains_equals_the_eager_value_and_propagates_nan():
    F, N = jnp.array([[2.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), 0.5 * jnp.eye(3)
    jitted = jax.jit(emp.whitened_gains)
    np.testing.assert_allclose(np.asarray(jitted(F, N)), np.asarray(emp.whitened_gains(F, N)), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(emp.whitened_gains(F, N)), [8.0, 2.0], rtol=1e-12)
    assert np.all(np.isnan(np.asarray(jitted(jnp.array([[NAN]]), jnp.eye(1)))))


@pytest.mark.parametrize("axes, base, needle", [
    ({0: [0.0, NAN]}, [0.0, 0.0], r"axes\[0\] must be finite"),
    ({1: [-INF, 0.0]}, [0.0, 0.0], r"axes\[1\] must be finite"),
    ({0: [0.0, 1.0]}, [0.0, NAN], "base_state must be finite"),
    ({0: [[0.0, 1.0]]}, [0.0, 0.0], r"axes\[0\] must be 1-D"),
])
def test_state_grid_refuses_non_finite_coordinates(axes, base, needle):
    with pytest.raises(emp.EmpowermentError, match=needle):
        emp.state_grid(axes, base)
