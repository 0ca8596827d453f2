"""Sweep a parameter: upright empowerment of the pendulum against its length ℓ.

    python examples/sweep_parameter.py
"""
from _heartbeat import Heartbeat  # examples/_heartbeat.py: progress lines on stderr

beat = Heartbeat()
beat.step("sweep_parameter.py: loading JAX and empowerment ...")

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import empowerment as emp

for l in (0.5, 1.0, 2.0, 4.0):
    beat.step(f"l = {l} m: compiling the measure for this pendulum and computing two values ...")
    pend = emp.discretize(emp.systems.pendulum(l=l), dt=0.01)
    up = float(emp.empowerment(pend, np.array([0.0, 0.0]), T_e=50, power=1.0))
    down = float(emp.empowerment(pend, np.array([np.pi, 0.0]), T_e=50, power=1.0))
    print(f"l = {l:3.1f} m: upright {up:.4f} nats, hanging {down:.4f} nats")
beat.done()
