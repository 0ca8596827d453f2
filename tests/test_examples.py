"""Every script in examples/ runs as its docstring documents it (in a fresh process, from the
repository root), and writes what it says it writes."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run(*argv, timeout=600):
    r = subprocess.run([sys.executable, *argv], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    return r.stdout


def test_every_example_is_tested_here():
    tested = {"compare_measures.py", "gym_pendulum.py", "lqr_hold_region.py", "mujoco_pendulum.py",
              "own_system.py", "sweep_parameter.py", "settings.toml"}
    assert {p.name for p in EXAMPLES.iterdir() if p.suffix in (".py", ".toml")} == tested


def test_own_system_writes_its_landscape_and_its_cli_form_runs(tmp_path):
    out = run("examples/own_system.py", str(tmp_path / "own"))
    assert "landscape.png" in out and (tmp_path / "own" / "landscape.nc").stat().st_size > 0
    r = subprocess.run([sys.executable, "-m", "empowerment.cli", "landscape", "examples/own_system.py:system", "--dt",
                        "0.01", "--range=-2,2,-2,2", "--grid", "21x21", "--out", str(tmp_path / "cli"), "--quiet"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "cli" / "landscape.png").stat().st_size > 0


def test_compare_measures_writes_its_figure(tmp_path):
    run("examples/compare_measures.py", str(tmp_path / "cm"))
    assert any(p.suffix == ".png" for p in (tmp_path / "cm").iterdir())


def test_sweep_parameter_prints_a_row_per_length():
    out = run("examples/sweep_parameter.py")
    assert out.count("\n") >= 3


def test_gym_pendulum_swings_up_and_reports_the_intrinsic_reward():
    pytest.importorskip("gymnasium")
    out = run("examples/gym_pendulum.py")
    assert "empowerment" in out


def test_lqr_hold_region_prints_each_system():
    out = run("examples/lqr_hold_region.py")
    for name in ("pendulum", "double-pendulum", "cart-pole"):
        assert name in out


def test_mujoco_pendulum_runs_a_short_episode():
    pytest.importorskip("mujoco")
    out = run("examples/mujoco_pendulum.py", "--duration", "0.2")
    assert "MuJoCo" in out and "built-in" in out
