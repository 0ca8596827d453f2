"""Run keys follow what a black box simulates, and the `outputs` package keeps its shape.

* A MuJoCo black box's `fingerprint()` (and so every run key made with it) changes with any
  parameter of its model, through the XML, through an included file only, or changed in place
  after loading, and stays equal for equal models: a resume or a completed output set is never
  taken from another model.
* Any black box's own `model_fingerprint` enters the run key; one that is not a JSON-able
  dict, or that would replace the key's own entries, is refused by name.
* `empowerment.outputs` keeps every name its callers use, each module under 600 lines and each
  function under 80.
"""

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import empowerment as emp
from empowerment import outputs

#: A one-hinge pendulum; `{mass}` [kg] and `{dt}` [s] are the parameters varied below.
PENDULUM = """<mujoco model="hinge">
  <option timestep="{dt}" integrator="RK4"/>
  <worldbody>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 1" mass="{mass}" diaginertia="0.01 0.01 0.01"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" ctrllimited="true" ctrlrange="-1 1"/></actuator>
</mujoco>"""


def _box(mass="1", dt="0.01", **kw):
    mujoco = pytest.importorskip("mujoco")
    from empowerment.adapters import mujoco as emj

    return emj.mujoco_system(mujoco.MjModel.from_xml_string(PENDULUM.format(mass=mass, dt=dt)), **kw)


def _key(system):
    return outputs.run_key({"landscape": "same settings"}, system=system)


def test_mujoco_run_key_changes_with_one_model_parameter_and_only_then():
    same_a, same_b = _box(), _box()
    assert same_a.fingerprint() == same_b.fingerprint() and _key(same_a) == _key(same_b)
    json.dumps(same_a.fingerprint())  # JSON-able
    heavier, finer = _box(mass="1.000001"), _box(dt="0.005")
    for other in (heavier, finer):
        assert other.fingerprint()["mujoco_model"] != same_a.fingerprint()["mujoco_model"]
        assert _key(other) != _key(same_a)
    # the frame skip is not the model's: it is the black box's dt, a setting of every key
    skipped = _box(frame_skip=5)
    assert skipped.fingerprint() == same_a.fingerprint() and skipped.dt == 5 * same_a.dt


def test_mujoco_fingerprint_sees_a_model_changed_after_loading():
    box = _box()
    before = _key(box)
    model = box.model_fingerprint.args[0]  # the MjModel the black box steps
    model.body_mass[1] *= 1.5
    assert _key(box) != before
    model.body_mass[1] /= 1.5
    assert _key(box) == before


def test_mujoco_fingerprint_holds_the_model_file_and_its_includes(tmp_path):
    pytest.importorskip("mujoco")
    from empowerment.adapters import mujoco as emj

    main = tmp_path / "hinge.xml"
    main.write_text(PENDULUM.format(mass="1", dt="0.01"))
    fp = emj.load(str(main)).fingerprint()
    assert set(fp) == {"mujoco_model", "model_file"}
    assert fp["mujoco_model"] == _box().fingerprint()["mujoco_model"]  # the same model, from a file
    main.write_text(PENDULUM.format(mass="1", dt="0.01") + "\n<!-- a comment: the same model -->\n")
    commented = emj.load(str(main)).fingerprint()
    assert commented["mujoco_model"] == fp["mujoco_model"] and commented["model_file"] != fp["model_file"]
    # a parameter in an included file only: the main file is unchanged, the compiled model is not
    text = PENDULUM.format(mass="1", dt="0.01")
    worldbody = text[text.index("<worldbody>"):text.index("</worldbody>") + len("</worldbody>")]
    main.write_text(text.replace(worldbody, '<include file="body.xml"/>'))
    (tmp_path / "body.xml").write_text(f"<mujoco>{worldbody}</mujoco>")
    first = emj.load(str(main))
    heavier = worldbody.replace('mass="1"', 'mass="2"')
    assert heavier != worldbody
    (tmp_path / "body.xml").write_text(f"<mujoco>{heavier}</mujoco>")
    second = emj.load(str(main))
    assert first.fingerprint()["model_file"] == second.fingerprint()["model_file"]
    assert first.fingerprint()["mujoco_model"] != second.fingerprint()["mujoco_model"]
    assert _key(first) != _key(second)


def _plain_box(**kw):
    def step(x, a):
        return x + 0.01 * np.array([x[1], np.sin(x[0]) + a[0]])

    return emp.BlackBoxSystem(step, state_dim=2, action_dim=1, dt=0.01, **kw)


def test_a_black_box_without_model_fingerprint_adds_nothing():
    box = _plain_box()
    assert box.fingerprint() == {}
    assert set(outputs.content_fingerprint(box)) == {"version", "inputs", "sources"}


def test_a_black_box_s_own_model_fingerprint_enters_the_run_key():
    v1, v2 = _plain_box(model_fingerprint=lambda: {"sim": "v1"}), _plain_box(model_fingerprint=lambda: {"sim": "v2"})
    assert outputs.content_fingerprint(v1)["sim"] == "v1"
    assert _key(v1) != _key(v2)
    assert _key(v1) == _key(_plain_box(model_fingerprint=lambda: {"sim": "v1"}))
    assert v1.replace(name="renamed").fingerprint() == {"sim": "v1"}  # travels with replace


@pytest.mark.parametrize("bad, match", [
    (lambda: ["not", "a", "dict"], "must return a dict with str keys, got list"),
    (lambda: {1: "x"}, "must return a dict with str keys, got keys"),
    (lambda: {"model": object()}, "must return a JSON-able dict"),
])
def test_a_model_fingerprint_that_is_not_a_json_dict_is_refused(bad, match):
    with pytest.raises(emp.EmpowermentError, match=match):
        _plain_box(model_fingerprint=bad).fingerprint()


def test_a_model_fingerprint_may_not_replace_the_keys_own_entries():
    with pytest.raises(emp.EmpowermentError, match="sets version"):
        outputs.content_fingerprint(_plain_box(model_fingerprint=lambda: {"version": "forged"}))
    with pytest.raises(emp.EmpowermentError, match="model_fingerprint must be a callable"):
        _plain_box(model_fingerprint={"sim": "v1"})


#: What the rest of the library and the tests use of `outputs` (grep `outputs.` in src, tests).
USED = ("LOCK", "MANIFEST", "TMP_PREFIX", "OutputExistsError", "OutputLockedError", "OutputSet", "OutputWriteError",
        "atomic_write", "begin_outputs", "cf_global_attributes", "check_targets", "command_key",
        "content_fingerprint", "flat_attributes", "is_temporary", "note_stderr", "output_lock", "require",
        "run_key", "save_figure", "tree_sha256", "write_json", "write_netcdf", "write_text")


def test_outputs_keeps_its_names_and_its_modules_small():
    assert set(USED) <= set(outputs.__all__)
    assert all(hasattr(outputs, n) for n in outputs.__all__)
    for path in sorted(Path(outputs.__file__).parent.glob("*.py")):
        text = path.read_text()
        assert text.count("\n") <= 600, path.name
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                assert node.end_lineno - node.lineno + 1 <= 80, f"{path.name}:{node.name}"
