r"""How far from upright can a clipped LQR still hold each inverted pendulum?

For the pendulum, the double pendulum (acrobot) and the cart-pole, all with $|a| \le 1$:

1. Linearize at upright, $A = \partial_x f(0)$ (`jax.jacfwd` of the drift), $B = g(0)$.
2. Continuous LQR with $Q = I$ (every state component weighted 1 in its own unit) and $R = 1$:
   $P$ from `scipy.linalg.solve_continuous_are`, $K = R^{-1}B^\top P$.
3. Closed loop $a = \mathrm{clip}(-Kx, -1, 1)$, the action held over each RK4 step of
   $\Delta t = 10^{-3}$ s, for 10 s, from rest at upright with the angle ($\theta_1$ for the double
   pendulum) offset by $\delta$.
4. "Held": after 10 s every angle is within 0.05 rad of upright (angles are not wrapped, so a
   full turn does not count) and every velocity is below 0.05 (rad/s or m/s); the cart may end
   anywhere on its rail. The largest held $\delta$ is bracketed on a grid and then bisected.

Run: `python examples/lqr_hold_region.py`. Needs scipy.
"""

from _heartbeat import Heartbeat  # examples/_heartbeat.py: progress lines on stderr

beat = Heartbeat()
beat.step("lqr_hold_region.py: loading JAX, SciPy and empowerment ...")

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np
from scipy.linalg import solve_continuous_are

import empowerment as emp

DT, SECONDS = 1e-3, 10.0
ANGLE_TOL, VELOCITY_TOL = 0.05, 0.05

# system, gravity scale the bound faces, the expected scale ("holds from / not from", rad); the
# offset angle is the system's first angle and every angle is checked (its task's `angles`)
CASES = [
    (emp.systems.pendulum(), "m g l = 9.81 N m", "about 0.1"),
    (emp.systems.double_pendulum(), "m2 lc2 g = 4.9 N m (shoulder: 19.6)", "0.01 / 0.03"),
    (emp.systems.cart_pole(), "(M+m) g = 10.8 N", "0.03 / 0.1"),
]


def lqr(system):
    x0 = jnp.zeros(system.state_dim)
    A = np.asarray(jax.jacfwd(system.drift)(x0, system.params))
    B = np.asarray(system.gain(x0, system.params))
    Q, R = np.eye(system.state_dim), np.eye(system.action_dim)
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    return A, B, K


def make_held(system, K, offset_index, angle_idx):
    disc = emp.discretize(system, dt=DT, method="rk4")
    bound = system.action_bound
    K = jnp.asarray(K)
    n_steps = disc.steps(SECONDS)
    vel_idx = jnp.arange(system.state_dim // 2, system.state_dim)
    angle_idx = jnp.asarray(angle_idx)
    w0 = jnp.zeros(disc.noise_dim)

    def run(delta):
        x0 = jnp.zeros(system.state_dim).at[offset_index].set(delta)

        def body(x, _):
            a = jnp.clip(-K @ x, -bound, bound)
            xn = disc.step(x, a, w0, disc.params)
            return xn, jnp.max(jnp.abs(xn[angle_idx]))

        xT, max_angle = jax.lax.scan(body, x0, None, length=n_steps)
        held = (jnp.all(jnp.abs(xT[angle_idx]) < ANGLE_TOL)
                & jnp.all(jnp.abs(xT[vel_idx]) < VELOCITY_TOL))
        return held, jnp.max(max_angle)

    return jax.jit(jax.vmap(run))


def hold_region(held_fn, hi=1.0, n_grid=201, tol=1e-5):
    """The largest δ held: a grid over [0, hi] brackets the first failure, bisection refines it."""
    grid = np.linspace(0.0, hi, n_grid)
    held, _ = held_fn(jnp.asarray(grid))
    held = np.asarray(held)
    if not held[0]:
        return 0.0, 0.0, False
    first_fail = int(np.argmin(held)) if not held.all() else None
    if first_fail is None:
        return hi, hi, True
    monotone = not held[first_fail:].any()  # no held δ beyond the first failing one
    lo, up = grid[first_fail - 1], grid[first_fail]
    while up - lo > tol:
        mids = np.linspace(lo, up, 10)[1:-1]  # 8 bisection-like probes at once
        h = np.asarray(held_fn(jnp.asarray(mids))[0])
        lo = mids[h].max() if h.any() else lo
        fails = mids[~h]
        fails = fails[fails > lo]
        up = fails.min() if fails.size else up
    return lo, up, monotone


def main():
    print(f"clipped continuous LQR (Q = I, R = 1), |a| <= bound, RK4 dt = {DT:g} s, {SECONDS:g} s;")
    print(f"held = final |angles| < {ANGLE_TOL} rad and |velocities| < {VELOCITY_TOL}\n")
    header = (f"{'system':16s} {'bound':>6s}  {'gravity scale':36s} {'held up to':>11s} "
              f"{'fails from':>11s} {'max angle':>9s}  {'expected: holds / not':>21s}")
    print(header)
    print("-" * len(header))
    for system, scale, ref in CASES:
        name, angles = system.name, system.task.angles
        beat.step(f"{name}: compiling its clipped-LQR episodes and bisecting the hold region ...")
        A, B, K = lqr(system)
        held_fn = make_held(system, K, angles[0], angles)
        lo, up, monotone = hold_region(held_fn)
        _, max_angle = held_fn(jnp.asarray([lo]))
        note = "" if monotone else "  (not monotone in δ: some larger δ held again)"
        print(f"{name:16s} {system.action_bound:6.1f}  {scale:36s} {lo:11.5f} {up:11.5f} "
              f"{float(max_angle[0]):9.4f}  {ref:>21s}{note}")
        closed = np.linalg.eigvals(A - B @ K)
        print(f"{'':16s} K = {np.array2string(K[0], precision=3)}; closed-loop eigenvalues "
              f"{np.array2string(np.sort_complex(closed), precision=3)}")
    beat.done()
    print("\nangles in rad; 'max angle' is the largest |angle| reached from the largest held δ.")
    print("static limits (beyond them |a| <= 1 cannot even hold the pole at rest): pendulum "
          f"asin(1/(m g l)) = {np.arcsin(1 / 9.81):.4f}, cart-pole arctan(1/((M+m) g)) = "
          f"{np.arctan(1 / (1.1 * 9.81)):.4f}")


if __name__ == "__main__":
    main()
