"""The double pendulum and the cart-pole against truths derived independently of their code.

Each model is checked against a Lagrangian written here from the positions of its bodies alone
(no equation of motion is copied): the energy it conserves, the equations of motion that
autodiff derives from it, its equilibria and their linear frequencies.
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import empowerment as emp  # noqa: E402

# ----------------------------------------------------------------------------------------------
# Independent mechanics: body positions → Lagrangian, energy, generalized forces.
# Coordinates: y up. Each body is (centre of mass position, mass, rotational inertia, absolute angle).


def _dp_bodies(q, p):
    """Double pendulum, θ₁ from upright, θ₂ relative to link 1; shoulder at the origin."""
    u1 = jnp.stack([jnp.sin(q[0]), jnp.cos(q[0])])
    u2 = jnp.stack([jnp.sin(q[0] + q[1]), jnp.cos(q[0] + q[1])])
    return [(p.lc1 * u1, p.m1, p.I1, q[0]), (p.l1 * u1 + p.lc2 * u2, p.m2, p.I2, q[0] + q[1])]


def _cp_bodies(q, p):
    """Cart at (x, 0); pole's point mass at (x − ℓ sin θ, ℓ cos θ), θ from upright."""
    cart = jnp.stack([q[0], 0.0 * q[0]])
    bob = jnp.stack([q[0] - p.l * jnp.sin(q[1]), p.l * jnp.cos(q[1])])
    return [(cart, p.M, 0.0, 0.0 * q[0]), (bob, p.m, 0.0, 0.0 * q[0])]


def _kinetic_potential(bodies, q, qd, p):
    (pos, dpos) = jax.jvp(lambda z: bodies(z, p), (q,), (qd,))
    T = sum(0.5 * m * (v @ v) + 0.5 * inertia * w**2
            for (_, m, inertia, _), (v, _, _, w) in zip(pos, dpos))
    V = sum(m * p.g * r[1] for (r, m, _, _) in pos)
    return T, V


def _energy(bodies, p, x):
    n = x.shape[0] // 2
    T, V = _kinetic_potential(bodies, x[:n], x[n:], p)
    return T + V


def _lagrangian_accel(bodies, p, generalized_force, q, qd, a):
    r"""$\ddot q$ from $\frac{d}{dt}\partial_{\dot q}L - \partial_q L = Q$, all by autodiff."""
    def L(q, qd):
        T, V = _kinetic_potential(bodies, q, qd, p)
        return T - V

    M = jax.hessian(L, argnums=1)(q, qd)
    rhs = generalized_force(q, a) + jax.grad(L, 0)(q, qd) - jax.jacfwd(jax.grad(L, 1), 0)(q, qd) @ qd
    return jnp.linalg.solve(M, rhs)


def _dp_force(q, a):
    # Virtual work of a torque a on link 2 and −a on link 1: a·δ(φ₂ − φ₁) = a·δθ₂.
    return a[0] * jax.grad(lambda z: (z[0] + z[1]) - z[0])(q)


def _cp_force(q, a):
    # Virtual work of a horizontal force a on the cart: a·δx_cart.
    return a[0] * jax.grad(lambda z: z[0])(q)


MODELS = {
    "double-pendulum": (emp.systems.double_pendulum, _dp_bodies, _dp_force),
    "cart-pole": (emp.systems.cart_pole, _cp_bodies, _cp_force),
}


def _hanging(name):
    if name == "double-pendulum":
        return jnp.array([jnp.pi, 0.0, 0.0, 0.0])  # (θ₁, θ₂) = (π, 0): both links down
    return jnp.array([0.0, jnp.pi, 0.0, 0.0])  # cart-pole: θ = π


# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", MODELS)
def test_vector_field_is_control_affine_with_the_documented_gain(name):
    # f(x) + g(x)(a + w): the response to the action is exactly g(x) (∂/∂a by autodiff at a
    # random state and action), and the noise enters the same way (h = g).
    sys = emp.systems.get(name)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, a = jnp.asarray(rng.normal(size=4)), jnp.asarray(rng.normal(size=1))
        Ja = jax.jacfwd(lambda u: sys.vector_field(x, u, jnp.zeros(1)))(a)
        Jw = jax.jacfwd(lambda w: sys.vector_field(x, a, w))(jnp.zeros(1))
        np.testing.assert_allclose(np.asarray(Ja), np.asarray(sys.gain(x, sys.params)), rtol=0, atol=1e-14)
        np.testing.assert_allclose(np.asarray(Jw), np.asarray(Ja), rtol=0, atol=1e-14)
        lin = sys.vector_field(x, a, jnp.zeros(1)) - sys.vector_field(x, jnp.zeros(1), jnp.zeros(1))
        np.testing.assert_allclose(np.asarray(lin), np.asarray(Ja @ a), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("name", MODELS)
def test_equations_of_motion_match_autodiff_lagrangian(name):
    factory, bodies, force = MODELS[name]
    sys = factory()
    rng = np.random.default_rng(0)
    n = 200
    q = jnp.asarray(rng.uniform(-np.pi, np.pi, (n, 2)))
    qd = jnp.asarray(rng.normal(0.0, 3.0, (n, 2)))
    a = jnp.asarray(rng.uniform(-2.0, 2.0, (n, 1)))
    x = jnp.concatenate([q, qd], axis=1)
    zero = jnp.zeros((n, 1))
    got = jax.vmap(sys.vector_field)(x, a, zero)
    qdd = jax.jit(jax.vmap(lambda q, qd, a: _lagrangian_accel(bodies, sys.params, force, q, qd, a)))(q, qd, a)
    np.testing.assert_allclose(got, jnp.concatenate([qd, qdd], axis=1), rtol=1e-10, atol=1e-10)
    # noise enters exactly like the action (h = g)
    np.testing.assert_allclose(jax.vmap(sys.vector_field)(x, zero, a), got, rtol=0, atol=1e-14)


def test_lagrangian_check_is_sensitive_to_parameters():
    # With other (asymmetric) parameters the model must still match: no default is hard-wired.
    sys = emp.systems.double_pendulum(m1=0.7, m2=1.3, l1=0.9, l2=1.4, lc1=0.35, lc2=0.6,
                                      I1=0.2, I2=0.45, g=9.81)
    x = jnp.array([0.4, -1.1, 0.7, 2.3])
    a = jnp.array([0.8])
    accel = jax.jit(lambda q, qd, a: _lagrangian_accel(_dp_bodies, sys.params, _dp_force, q, qd, a))
    want = accel(x[:2], x[2:], a)
    np.testing.assert_allclose(sys.vector_field(x, a, jnp.zeros(1))[2:], want, rtol=1e-10, atol=1e-10)
    sys = emp.systems.cart_pole(M=2.3, m=0.7, l=1.3, g=9.8)
    accel = jax.jit(lambda q, qd, a: _lagrangian_accel(_cp_bodies, sys.params, _cp_force, q, qd, a))
    want = accel(x[:2], x[2:], a)
    np.testing.assert_allclose(sys.vector_field(x, a, jnp.zeros(1))[2:], want, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name, x0", [
    ("double-pendulum", [np.pi / 2, 0.3, 1.0, -2.0]),
    ("double-pendulum", [2.5, -1.0, 0.0, 4.0]),
    ("cart-pole", [0.0, np.pi / 2, 0.5, -3.0]),
    ("cart-pole", [1.0, 2.0, -1.0, 6.0]),
])
def test_energy_conserved_without_action(name, x0):
    factory, bodies, _ = MODELS[name]
    sys = factory()
    x0 = jnp.asarray(x0, dtype=float)
    traj = emp.nominal_trajectory(emp.discretize(sys, dt=1e-3, method="rk4"), x0, 5000)  # 5 s
    E = jax.vmap(lambda x: _energy(bodies, sys.params, x))(traj)
    # relative to the energy above the hanging rest state (the minimum of the energy)
    scale = float(E[0] - _energy(bodies, sys.params, _hanging(name)))
    assert scale > 0.1
    drift = float(jnp.max(jnp.abs(E - E[0]))) / scale
    assert drift < 1e-8, drift
    # and the motion is not trivial: the state moved a lot
    assert float(jnp.max(jnp.abs(traj[:, 1] - traj[0, 1]))) > 1.0


@pytest.mark.parametrize("name", MODELS)
def test_equilibria_and_their_stability(name):
    factory, bodies, _ = MODELS[name]
    sys = factory()
    p = sys.params
    up, down = jnp.zeros(4), _hanging(name)
    for x in (up, down):
        np.testing.assert_allclose(sys.drift(x, p), 0.0, atol=1e-14)
    if name == "double-pendulum":  # the two folded equilibria too
        for x in ([0.0, np.pi, 0, 0], [np.pi, np.pi, 0, 0]):
            np.testing.assert_allclose(sys.drift(jnp.asarray(x, dtype=float), p), 0.0, atol=1e-14)

    def lin_eigs(x):
        return np.linalg.eigvals(np.asarray(jax.jacfwd(sys.drift)(x, p)))

    def lagrangian_eigs(x):
        # small oscillations: M q̈ = −K q, M = ∂²T/∂q̇², K = ∂²V/∂q²  ⇒  λ² = eig(−M⁻¹K)
        q = x[:2]
        M = jax.hessian(lambda qd: _kinetic_potential(bodies, q, qd, p)[0])(jnp.zeros(2))
        K = jax.hessian(lambda z: _kinetic_potential(bodies, z, jnp.zeros(2), p)[1])(q)
        lam2 = np.linalg.eigvals(-np.linalg.solve(np.asarray(M), np.asarray(K))).astype(complex)
        return np.concatenate([np.sqrt(lam2), -np.sqrt(lam2)]), np.linalg.eigvalsh(np.asarray(K))

    for x in (up, down):
        want, _ = lagrangian_eigs(x)
        np.testing.assert_allclose(np.sort_complex(np.round(lin_eigs(x), 9)),
                                   np.sort_complex(np.round(want, 9)), atol=1e-7)

    ev_down, K_down = lin_eigs(down), lagrangian_eigs(down)[1]
    assert np.max(np.abs(ev_down.real)) < 1e-9  # a centre: no growth (no friction, no decay)
    assert np.max(np.abs(ev_down.imag)) > 1.0  # it oscillates
    ev_up, K_up = lin_eigs(up), lagrangian_eigs(up)[1]
    assert np.max(ev_up.real) > 1.0  # a saddle: it falls
    # hanging is the potential minimum (stable in Lyapunov's sense), upright is not
    if name == "double-pendulum":
        assert np.all(K_down > 0) and np.any(K_up < 0)
    else:  # the cart position is cyclic: one zero direction
        assert np.isclose(K_down[0], 0.0, atol=1e-12) and K_down[1] > 0 and K_up[0] < 0


def test_cart_pole_upright_rate_closed_form():
    # linearized at upright: θ̈ = (M+m) g θ / (M ℓ) + a / (M ℓ), ẍ = m g θ / M + a / M
    M, m, l, g = 1.0, 0.1, 0.5, 9.81
    sys = emp.systems.cart_pole()
    A = np.asarray(jax.jacfwd(sys.drift)(jnp.zeros(4), sys.params))
    B = np.asarray(sys.gain(jnp.zeros(4), sys.params))
    np.testing.assert_allclose(A[3, 1], (M + m) * g / (M * l), rtol=1e-14)
    np.testing.assert_allclose(A[2, 1], m * g / M, rtol=1e-14)
    np.testing.assert_allclose(B[:, 0], [0, 0, 1 / M, 1 / (M * l)], rtol=1e-14)


def test_cart_force_moves_cart_forward():
    sys = emp.systems.cart_pole()
    rng = np.random.default_rng(1)
    for x in rng.normal(0, 3, (20, 4)):
        assert float(sys.gain(jnp.asarray(x), sys.params)[2, 0]) > 0  # ∂ẍ/∂a > 0 everywhere
    disc = emp.discretize(sys, dt=1e-3)
    step = jax.jit(lambda x, a: disc.step(x, a, jnp.zeros(1), disc.params))
    for x0 in (jnp.zeros(4), _hanging("cart-pole")):
        for sign in (1.0, -1.0):
            x = x0
            for _ in range(200):  # 0.2 s of a held push
                x = step(x, jnp.array([sign]))
            assert sign * float(x[0]) > 0 and sign * float(x[2]) > 0


def test_cart_force_is_the_rate_of_horizontal_momentum():
    # Newton for the whole system: the cart force is the only horizontal external force, so the
    # total horizontal momentum P = Σ m ẋ_i grows at exactly dP/dt = a.
    sys = emp.systems.cart_pole()
    disc = emp.discretize(sys, dt=1e-3)
    a = jnp.array([0.7])

    def body(x, _):
        xn = disc.step(x, a, jnp.zeros(1), disc.params)
        return xn, xn

    x0 = jnp.array([0.0, 2.0, 0.3, -1.5])
    _, xs = jax.lax.scan(body, x0, None, length=3000)

    def momentum(x):
        pos, vel = jax.jvp(lambda q: _cp_bodies(q, sys.params), (x[:2],), (x[2:],))
        return sum(m * v[0] for (_, m, _, _), (v, _, _, _) in zip(pos, vel))

    P = jax.vmap(momentum)(xs)
    t = 1e-3 * np.arange(1, 3001)
    np.testing.assert_allclose(P - momentum(x0), 0.7 * t, atol=1e-10)


@pytest.mark.parametrize("name, index, limit", [("double-pendulum", 0, np.pi / 2), ("cart-pole", 1, 0.25)])
def test_bound_too_weak_to_lift_directly(name, index, limit):
    # A held maximal action from hanging at rest never raises the pole/chain far: it must pump.
    sys = emp.systems.get(name)
    disc = emp.discretize(sys, dt=1e-3)
    a = jnp.array([sys.action_bound])

    def body(x, _):
        xn = disc.step(x, a, jnp.zeros(1), disc.params)
        return xn, xn

    x0 = _hanging(name)
    _, xs = jax.lax.scan(body, x0, None, length=5000)
    assert float(jnp.max(jnp.abs(xs[:, index] - x0[index]))) < limit
