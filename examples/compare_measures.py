"""Compare the three measures on one pendulum landscape slice and plot them side by side.

The settings are the library's defaults, t_e = 0.5 s at Δt = 0.1 s, P = 40 (N·m)² s, Q = 1 (N·m)²/s
(the authors' script's numbers read in the library's units, about 10× the script's power and
process noise; its own channel is P = 4, Q = 0.1: `empowerment.measure_spec.from_script_units`).

    python examples/compare_measures.py out_dir
"""
import sys
from pathlib import Path

from _heartbeat import Heartbeat  # examples/_heartbeat.py: progress lines on stderr

beat = Heartbeat()
beat.step("compare_measures.py: loading JAX and empowerment ...")

import jax

jax.config.update("jax_enable_x64", True)

from empowerment import MeasureSpec, outputs, plotting, systems
from empowerment.experiments.landscape_files import compute_landscape
from empowerment.measures import MEASURES

out = Path(sys.argv[1] if len(sys.argv) > 1 else "compare_measures")
out.mkdir(parents=True, exist_ok=True)
fig, axes = plotting.subplots(1, 3, figsize=(12, 3.6))
for ax, m in zip(axes, MEASURES):
    beat.step(f"{m}: compiling the measure and computing a 41 x 41 landscape ...")
    spec = MeasureSpec(measure=m, horizon=0.5, dt=0.1, power=40.0, process_noise=1.0)
    ds = compute_landscape(systems.pendulum(), spec, grid=(41, 41))
    plotting.landscape_axes(ax, ds, title=plotting.MEASURE_LABELS[m])
    print(f"{m}: max {float(ds[next(iter(ds.data_vars))].max()):.3f} nats")
beat.step("drawing the figure ...")
print(outputs.save_figure(fig, out / "compare_measures.png", dpi=120))
beat.done()
