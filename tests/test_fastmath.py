"""`_fastmath.sincos`: accuracy of the polynomial path against libm (and an exact reference when
mpmath is installed), the large-argument and special-value paths, batching and derivatives."""

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from empowerment import _fastmath
from empowerment._fastmath import COND_MIN_SIZE, FAST_LIMIT, sincos

RNG = np.random.default_rng(20261215)


def _ulps(got, ref):
    """|got - ref| in units of the last place of ref (spacing of |ref|; ref = 0 counts as 1)."""
    ref = np.asarray(ref, dtype=float)
    return np.abs(np.asarray(got) - ref) / np.spacing(np.maximum(np.abs(ref), np.finfo(float).tiny))


def _near(points, n_ulps=3):
    """The doubles within n_ulps of each point (the hardest arguments for the reduction)."""
    points = np.asarray(points, dtype=float)
    steps = np.arange(-n_ulps, n_ulps + 1)[:, None] * np.spacing(points)[None, :]
    return (points[None, :] + steps).ravel()


ARGUMENTS = {
    "uniform |x| <= 1e4": RNG.uniform(-1e4, 1e4, 400_000),
    "uniform |x| <= 4": RNG.uniform(-4.0, 4.0, 200_000),
    "log-uniform 1e-300..1e4": np.exp(RNG.uniform(np.log(1e-300), np.log(1e4), 200_000)) * RNG.choice([-1.0, 1.0], 200_000),
    "next to k pi/2, |k| < 6400": _near(np.arange(-6400, 6400) * (np.pi / 2)),
    "next to odd k pi/4, |k| < 12800": _near((np.arange(-6400, 6400) + 0.5) * (np.pi / 2)),
}

fast = jax.jit(sincos)


@pytest.mark.parametrize("name", list(ARGUMENTS))
def test_within_two_ulps_of_libm_on_the_polynomial_path(name):
    x = ARGUMENTS[name]
    assert x.size >= COND_MIN_SIZE and np.max(np.abs(x)) <= FAST_LIMIT  # the polynomial path
    s, c = fast(x)
    assert np.max(_ulps(s, np.sin(x))) <= 2.0
    assert np.max(_ulps(c, np.cos(x))) <= 2.0
    # The polynomial path called directly gives the same bits (the conditional only chooses).
    s2, c2 = jax.jit(_fastmath._sincos_poly)(x)
    np.testing.assert_array_equal(s, s2)
    np.testing.assert_array_equal(c, c2)


def test_within_one_and_a_half_ulps_of_the_exact_value():
    mp = pytest.importorskip("mpmath")
    mp.mp.prec = 200
    x = np.concatenate([RNG.uniform(-1e4, 1e4, 3000), ARGUMENTS["next to k pi/2, |k| < 6400"][::40],
                        _near([k * float(mp.pi / 2) for k in (1, 2, 3, 1000, 40000, 63661)])])
    x = np.concatenate([x, np.zeros(COND_MIN_SIZE)])  # keep the polynomial path
    s, c = map(np.asarray, fast(x))
    worst = 0.0
    for xi, si, ci in zip(x[: -COND_MIN_SIZE], s, c):
        for got, fn in ((si, mp.sin), (ci, mp.cos)):
            ref = fn(mp.mpf(float(xi)))
            worst = max(worst, float(abs(mp.mpf(float(got)) - ref) / mp.mpf(np.spacing(abs(float(ref))))))
    assert worst <= 1.5


def test_large_arguments_and_special_values_use_libm():
    x = np.array([FAST_LIMIT * (1 + 1e-15), -2e5, 1e6, 1e22, -1e300, 1.7976931348623157e308,
                  np.inf, -np.inf, np.nan] + [0.5] * COND_MIN_SIZE)
    s, c = map(np.asarray, fast(x))
    np.testing.assert_array_equal(s[:9], np.asarray(jax.jit(jnp.sin)(x[:9])))
    np.testing.assert_array_equal(c[:9], np.asarray(jax.jit(jnp.cos)(x[:9])))
    np.testing.assert_allclose(s[:6], np.sin(x[:6]), rtol=1e-15, atol=0)
    assert np.all(np.isnan(s[6:9])) and np.all(np.isnan(c[6:9]))
    # The small arguments of a batch that contains large ones keep the polynomial's values.
    s_small, c_small = fast(x[9:])
    np.testing.assert_array_equal(s[9:], s_small)
    np.testing.assert_array_equal(c[9:], c_small)


def test_signed_zero_and_subnormals():
    x = np.concatenate([[0.0, -0.0, 5e-324, -5e-324, 1e-310, np.finfo(float).tiny, 1e-200],
                        np.full(COND_MIN_SIZE, 0.25)])
    s, c = map(np.asarray, fast(x))
    np.testing.assert_array_equal(s[:6], x[:6])  # sin x = x, bit for bit, sign included
    assert np.signbit(s[1]) and not np.signbit(s[0])
    assert s[6] == x[6]
    np.testing.assert_array_equal(c[:7], 1.0)


def test_identity_and_symmetry():
    x = RNG.uniform(-100.0, 100.0, 4 * COND_MIN_SIZE)
    s, c = map(np.asarray, fast(x))
    np.testing.assert_allclose(s * s + c * c, 1.0, rtol=0, atol=4e-16)
    sn, cn = map(np.asarray, fast(-x))
    np.testing.assert_array_equal(sn, -s)  # odd and even exactly: the reduction is symmetric
    np.testing.assert_array_equal(cn, c)


def test_small_inputs_and_other_dtypes_are_xlas_own():
    x = RNG.uniform(-4.0, 4.0, COND_MIN_SIZE - 1)
    s, c = fast(x)
    np.testing.assert_array_equal(s, jax.jit(jnp.sin)(x))
    np.testing.assert_array_equal(c, jax.jit(jnp.cos)(x))
    x32 = jnp.asarray(x[:10], dtype=jnp.float32)
    s32, c32 = sincos(x32)
    assert s32.dtype == jnp.float32
    np.testing.assert_array_equal(s32, jnp.sin(x32))
    np.testing.assert_array_equal(c32, jnp.cos(x32))
    s0, c0 = fast(np.zeros((0, 3)))
    assert s0.shape == c0.shape == (0, 3)


def test_vmap_decides_for_the_whole_batch():
    x = RNG.uniform(-10.0, 10.0, (2 * COND_MIN_SIZE, 3))
    s, c = jax.jit(jax.vmap(sincos))(x)
    s_all, c_all = jax.jit(_fastmath._sincos_poly)(x)  # polynomial everywhere
    np.testing.assert_array_equal(s, s_all)
    np.testing.assert_array_equal(c, c_all)
    x[7, 1] = 3e5  # one large element: libm there, the polynomial elsewhere
    s, c = map(np.asarray, jax.jit(jax.vmap(sincos))(x))
    assert s[7, 1] == np.asarray(jax.jit(jnp.sin)(x[7, 1]))
    mask = np.ones(x.shape, bool)
    mask[7, 1] = False
    np.testing.assert_array_equal(s[mask], np.asarray(s_all)[mask])
    # Inside a scan, as the measures call it.
    step = jax.jit(jax.vmap(lambda y: jax.lax.scan(lambda v, _: (v + 1e-3 * sincos(v)[0], None), y, None, length=5)[0]))
    y = x[:, 0]
    ref = y
    for _ in range(5):
        ref = ref + 1e-3 * np.sin(ref)
    np.testing.assert_allclose(step(y), ref, rtol=1e-15, atol=0)


@pytest.mark.parametrize("n", [1, COND_MIN_SIZE])
def test_derivatives(n):
    x = jnp.asarray(RNG.uniform(-5.0, 5.0, n))
    s, c = sincos(x)
    ds = jax.jit(jax.vmap(jax.grad(lambda t: sincos(t)[0])))(x)
    dc = jax.jit(jax.vmap(jax.grad(lambda t: sincos(t)[1])))(x)
    np.testing.assert_array_equal(ds, c)
    np.testing.assert_array_equal(dc, -s)
    d2 = jax.jit(jax.vmap(jax.hessian(lambda t: sincos(t)[0])))(x)  # reverse over forward
    np.testing.assert_array_equal(d2, -s)
    _, t = jax.jvp(lambda v: sincos(v), (x,), (2.0 * jnp.ones_like(x),))
    np.testing.assert_array_equal(t[0], 2.0 * c)
    jac = jax.jacfwd(lambda v: sincos(v)[1])(x[:3])  # forward over a batch of tangents
    np.testing.assert_array_equal(jnp.diag(jac), -sincos(x[:3])[0])  # 3 elements: libm's values


def test_float64_constants():
    # P1 and P2 carry 33 significant bits (so k * P1, k * P2 are exact for |k| < 2^20), and
    # P1 + P2 + P3 is pi/2 to far below a double's rounding.
    for p in (_fastmath._PIO2_1, _fastmath._PIO2_2):
        mantissa, _ = math.frexp(p)
        assert (mantissa * 2**33).is_integer()
    assert _fastmath._PIO2_1 + _fastmath._PIO2_2 + _fastmath._PIO2_3 == np.pi / 2
    assert _fastmath._TWO_OVER_PI == 2 / np.pi


def test_nested_vmaps_count_the_whole_batch():
    x = RNG.uniform(-3.0, 3.0, (64, 32))  # 2048 elements, 32 per inner batch
    s = jax.jit(jax.vmap(jax.vmap(lambda v: sincos(v)[0])))(x)
    np.testing.assert_array_equal(s, jax.jit(_fastmath._sincos_poly)(x)[0])


def test_a_sharded_batch_decides_per_device_without_communication():
    # Two XLA host devices in a fresh process: an SPMD program over a batch sharded in two gives
    # the single-device values bit for bit, with one conditional per device and no all-reduce.
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import empowerment as emp
        emp.use_cpu_cores(2)
        import jax, jax.numpy as jnp, numpy as np
        jax.config.update("jax_enable_x64", True)
        from jax.sharding import Mesh, NamedSharding, PartitionSpec as P
        from empowerment._fastmath import sincos, _sincos_poly
        assert len(jax.devices()) == 2
        sharded = NamedSharding(Mesh(np.array(jax.devices()), ("b",)), P("b"))
        x = np.random.default_rng(1).uniform(-5.0, 5.0, 4096)
        x[3000] = 1e7  # one large argument, on the second device only
        # y <- sin y twice, nothing else (XLA contracts other arithmetic into FMAs as it fuses).
        f = jax.jit(jax.vmap(lambda v: jax.lax.scan(lambda y, _: (sincos(y)[0], None), v, None, length=2)[0]),
                    out_shardings=sharded)
        xs = jax.device_put(x, sharded)
        got = np.asarray(f(xs))
        once = np.array(jax.jit(_sincos_poly)(x)[0])
        once[3000] = jax.jit(jnp.sin)(x[3000])
        np.testing.assert_array_equal(got, np.asarray(jax.jit(_sincos_poly)(once)[0]))
        text = f.lower(xs).compile().as_text()
        print(text.count("all-reduce("), text.count("conditional("))
    """)
    r = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["0", "1"]


def test_forward_over_reverse_derivatives_through_the_fast_path_agree_with_libm():
    # jax.hessian and jacfwd(grad) inline the custom_vmap and differentiate its rule; a rule
    # that bound the same custom_vmap again recursed without end (the gradient rule's stability
    # analysis died of it). Checked on a batch large enough for the polynomial path.
    def f(x, sc):
        def body(c, _):
            s, co = sc(c)
            return c + 0.1 * s * co, None
        return jnp.sum(jax.lax.scan(body, x, None, length=3)[0])

    fast = partial(f, sc=sincos)
    libm = partial(f, sc=lambda c: (jnp.sin(c), jnp.cos(c)))
    x = jnp.linspace(-3.0, 3.0, 64)
    np.testing.assert_allclose(jax.hessian(fast)(x), jax.hessian(libm)(x), rtol=1e-13, atol=1e-15)
    batch = jnp.linspace(-1.0, 1.0, 32).reshape(16, 2)
    hvp = lambda g: jax.jacfwd(jax.grad(lambda y: jnp.sum(jax.vmap(g)(y))))(batch)
    np.testing.assert_allclose(hvp(fast), hvp(libm), rtol=1e-13, atol=1e-15)
