"""Swing up the shipped MuJoCo pendulum with the greedy empowerment controller, in MuJoCo's
physics, and compare a value with the built-in JAX pendulum (at the library's default P = 40 (N·m)² s
and Q = 1 (N·m)²/s, about 10× the authors' script's power and process noise).

    pip install -e ".[mujoco]"
    python examples/mujoco_pendulum.py [--duration 30] [--model path/to/model.xml]
"""

import argparse
import json

from _heartbeat import Heartbeat  # examples/_heartbeat.py: progress lines on stderr

beat = Heartbeat()
beat.step("mujoco_pendulum.py: loading JAX, MuJoCo and empowerment ...")

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import empowerment as emp
from empowerment import control
from empowerment.adapters import mujoco as emj


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--model", default="pendulum", help="a shipped model name or an MJCF file")
    p.add_argument("--duration", type=float, default=30.0)
    args = p.parse_args()

    # One value on both sides: the MuJoCo model stepped 10 x 0.01 s (RK4) per Δt = 0.1 s, and
    # the built-in pendulum discretized the same way.
    mj = emj.load("pendulum", frame_skip=10)
    ref = emp.discretize(emp.systems.pendulum(), dt=0.1, substeps=10)
    kw = {"T_e": 5, "power": 40.0, "process_noise": 1.0}
    x = np.array([np.pi, 0.0])
    beat.step("the empowerment at hanging in MuJoCo (compiling the measure first) ...")
    in_mujoco = float(emp.empowerment(mj, x, **kw))
    beat.step("the same value in the built-in JAX pendulum (compiling its measure) ...")
    in_jax = float(emp.empowerment(ref, x, **kw))
    print(f"empowerment at hanging: MuJoCo {in_mujoco:.9f} nats, built-in {in_jax:.9f} nats")

    # What emj.run_controller(model) runs, spelt out to show the episode's progress bar: the model's
    # default controller on a host plant stepping MuJoCo, one decision at a time.
    controller = control.default_controller(emj.load(args.model))
    beat.step(f"swinging up {args.model} in MuJoCo for {args.duration:g} s: compiling the controller's measure, "
              "then a bar over the decisions ...")
    _, summary = control.run(emj.host_plant(args.model, controller), duration=args.duration, seed=0, progress=True)
    beat.done()
    summary.pop("settings")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
