"""Swing up the shipped MuJoCo pendulum with the greedy empowerment controller, in MuJoCo's
physics, and compare a value with the built-in JAX pendulum (at the library's default P = 40 (N·m)² s
and Q = 1 (N·m)²/s, about 10× the authors' script's power and process noise).

    pip install -e ".[mujoco]"
    python examples/mujoco_pendulum.py [--duration 30] [--model path/to/model.xml]
"""

import argparse
import json

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402
from empowerment.adapters import mujoco as emj  # noqa: E402


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--model", default="pendulum", help="a shipped model name or an MJCF file")
    p.add_argument("--duration", type=float, default=30.0)
    args = p.parse_args()

    # One value on both sides: the MuJoCo model stepped 10 x 0.01 s (RK4) per Δt = 0.1 s, and
    # the built-in pendulum discretized the same way.
    mj = emj.load("pendulum", frame_skip=10)
    ref = emp.discretize(emp.systems.pendulum(), dt=0.1, substeps=10)
    kw = dict(T_e=5, power=40.0, process_noise=1.0)
    x = np.array([np.pi, 0.0])
    print(f"empowerment at hanging: MuJoCo {float(emp.empowerment(mj, x, **kw)):.9f} nats, "
          f"built-in {float(emp.empowerment(ref, x, **kw)):.9f} nats")

    episode, summary = emj.run_controller(args.model, duration=args.duration, seed=0)
    summary.pop("settings")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
