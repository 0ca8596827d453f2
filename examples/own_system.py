"""Define your own system (a damped oscillator) and draw its empowerment landscape.

    python examples/own_system.py out_dir
or from the command line, since `system` below is a ControlSystem:
    empowerment landscape examples/own_system.py:system --dt 0.01 --range=-2,2,-2,2 --grid 41x41 --out runs/own
"""
import sys

if __name__ == "__main__":  # not when the CLI imports `system` from this file
    from _heartbeat import Heartbeat  # examples/_heartbeat.py: progress lines on stderr

    beat = Heartbeat()
    beat.step("own_system.py: loading JAX and empowerment ...")

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)

import empowerment as emp
from empowerment.experiments.landscape_files import compute_landscape, write_landscape

system = emp.ControlSystem(
    drift=lambda x, p: jnp.stack([x[1], -p["k"] * jnp.sin(x[0]) - p["c"] * x[1] ** 3]),
    gain=lambda x, p: jnp.array([[0.0], [1.0]]),
    params={"k": 2.0, "c": 0.5}, state_dim=2, action_dim=1, name="my-oscillator",
    state_names=("q", "q_dot"), state_units=("m", "m/s"), action_units="N",
)

if __name__ == "__main__":
    beat.step("compiling the measure and computing the 41 x 41 landscape ...")
    ds = compute_landscape(system, emp.MeasureSpec(horizon=0.5, dt=0.01), grid=(41, 41), ranges=((-2, 2), (-2, 2)))
    beat.step("writing the landscape and its figure ...")
    print(write_landscape(ds, sys.argv[1] if len(sys.argv) > 1 else "own_system", force=True))
    beat.done()
