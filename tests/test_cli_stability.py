"""`empowerment stability SYSTEM` for a system whose default rule runs on the host.

The whole-trajectory rule (the double pendulum's default) re-solves its plan by IPOPT
iterations and has no closed-form linearization. Given no --rule, the command analyses the
receding-horizon planner and says so; given --rule trajectory, it refuses in one line. The
pendulum with the trajectory rule as its task's default stands in for the double pendulum,
whose planner program takes minutes to trace and compile.
"""

import json
import textwrap

from empowerment.cli import main

MODEL = textwrap.dedent("""
    import dataclasses
    import empowerment as emp
    _p = emp.systems.pendulum()
    system = _p.replace(task=dataclasses.replace(_p.task, controller={"rule": "trajectory"}))
""")


def test_a_host_rule_by_default_is_replaced_by_the_planner_and_said(tmp_path, capsys):
    model = tmp_path / "model.py"
    model.write_text(MODEL)
    assert main(["stability", f"{model}:system", "--json", "--no-cache"]) == 0
    out = capsys.readouterr()
    default = json.loads(out.out)
    assert "default rule 'trajectory'" in out.err and "(--rule plan) instead" in out.err
    # The planner's own settings (not the trajectory rule's), and its analysis: it holds upright.
    assert default["settings"]["decision"]["rule"] == "plan"
    assert "plan_horizon" in default["settings"]["decision"]
    assert 0.0 < default["spectral_radius"] < 1.0


def test_the_trajectory_rule_asked_for_by_name_is_refused_in_one_line(tmp_path, capsys):
    model = tmp_path / "model.py"
    model.write_text(MODEL)
    assert main(["stability", f"{model}:system", "--rule", "trajectory", "--no-cache"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and "no closed-form linearization" in err[-1] and "--rule plan" in err[-1]
