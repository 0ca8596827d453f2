#!/usr/bin/env python
r"""The measure map of issue 19: for which measure and window does a held swing-up of the double
pendulum beat staying at hanging, summed along 60 s?

For each measure (empowerment, kicked CEF, controlled Lyapunov), window t_e (0.5, 1, 2 s at
Δt = 0.1 s), process noise Q (1 and 0.1 (N·m)²/s), and observation (the full state, or the angles
only, observation = (0, 1)), with P = 40 (N·m)² s and unit observation noise, on the built-in
double pendulum:

- the measure [nats] at hanging at rest (π, 0, 0, 0) and at upright at rest (0, 0, 0, 0);
- the mean along the feasible held swing-up (the reward-based reference of
  `bench_trajectory.py reference`: min ∫a² dt, upright at rest at 40.5 s, |a| ≤ 1; not the
  library's method, only a witness that the manoeuvre exists);
- the 60 s integrals [nat·s], the measure sampled every τ = 0.05 s and summed times τ:
  "stay hanging" = 60 s at hanging; "swing, then hold" = the reference's 810 segment ends, then
  upright at rest to 60 s. The ratio swing/stay > 1 is necessary (not sufficient) for the held
  swing-up to be the whole-trajectory optimum of that objective.

    python bench/measure_map.py [--out bench/results/trajectory/measure_map.json]

The reference must exist (`python bench/bench_trajectory.py reference`, about 6-8 min).
"""

from __future__ import annotations

import argparse
import itertools
import json
import pathlib
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import bench_trajectory as bt  # noqa: E402

MEASURES = ("empowerment", "kicked-cef", "controlled-lyapunov")
HORIZONS = (0.5, 1.0, 2.0)
NOISES = (1.0, 0.1)
OBSERVATIONS = (None, (0, 1))
DURATION = 60.0


def row(dp, ref_states, measure, horizon, noise, observation):
    spec = emp.MeasureSpec(measure, horizon=horizon, dt=0.1, power=40.0, process_noise=noise,
                           observation=observation)
    fn = jax.jit(jax.vmap(spec.bind(dp)))
    t0 = time.perf_counter()
    ends = jnp.asarray(ref_states[1:])
    along = np.asarray(fn(ends))
    hang, up = (float(v) for v in fn(jnp.asarray([[np.pi, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])))
    tau = bt.TAU
    n_total = int(round(DURATION / tau))
    stay = n_total * hang * tau
    swing = (float(np.sum(along)) + (n_total - len(along)) * up) * tau
    return {"measure": measure, "horizon_s": horizon, "process_noise": noise,
            "observation": "full" if observation is None else "angles", "hanging": hang, "upright": up,
            "mean_along_swing": float(np.mean(along)), "min_along_swing": float(np.min(along)),
            "stay_hanging_60s": stay, "swing_then_hold_60s": swing, "ratio": swing / stay if stay else np.nan,
            "wall_s": time.perf_counter() - t0}


def table(rows) -> str:
    head = ("| measure | t_e | Q | observed | hanging | upright | mean along the swing | 60 s: stay hanging | "
            "60 s: swing, then hold | swing / stay |\n|---|---|---|---|---|---|---|---|---|---|")
    lines = [f"| {r['measure']} | {r['horizon_s']:g} s | {r['process_noise']:g} | {r['observation']} | "
             f"{r['hanging']:.3f} | {r['upright']:.3f} | {r['mean_along_swing']:.3f} | {r['stay_hanging_60s']:.1f} | "
             f"{r['swing_then_hold_60s']:.1f} | {r['ratio']:.2f} |" for r in rows]
    return "\n".join([head, *lines])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(bt.RESULTS / "measure_map.json"))
    a = ap.parse_args(argv)
    dp = bt.system()
    ref = bt.reference()  # cached; computes it if missing
    rows = []
    for measure, horizon, noise, obs in itertools.product(MEASURES, HORIZONS, NOISES, OBSERVATIONS):
        r = row(dp, ref["states"], measure, horizon, noise, obs)
        rows.append(r)
        print(json.dumps(r), flush=True)
        pathlib.Path(a.out).write_text(json.dumps({"rows": rows, "machine": bt.machine(),
                                                   "reference": "bench/results/trajectory/reference.npz (reward-"
                                                                "based: min ∫a² dt, upright at rest at 40.5 s)"},
                                                  indent=1))
    print(table(rows))


if __name__ == "__main__":
    sys.exit(main())
