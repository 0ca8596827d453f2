"""The hostile-input campaign: every malformed command line and settings file the CLI must refuse.

One table, `CASES`, read by `tests/test_cli_and_errors.py::test_hostile_input_is_one_line_exit_2`
(one test per case) and by `bench/hostile_inputs.py` (a table of how many each command handled
cleanly). A case is a command line, optionally the text of a TOML settings file, and the words
the one-line error must contain. Handled cleanly means (`problems` says what is not):

- exit code 2 and exactly one error line on stderr, starting with "empowerment", with no
  traceback and no argparse usage block, containing every one of the case's words;
- no other line, except, where the case loads a user's file.py, the one note saying which
  file's code runs (the case names that file);
- nothing written: no file or folder appears in the scratch folder the command runs in;
- refused before any work: within `REFUSED_WITHIN_S` seconds.

In a case's command line (and its words), `{tmp}` is the scratch folder, which holds `FILES`
and the named pipes `FIFOS`,
and `{config}` is the case's TOML file, `{tmp}/c.toml`. A case that needs an optional package
(gymnasium, mujoco) says so in `needs`.

This module has no tests of its own (pytest collects `test_*.py` only); it imports nothing but
the standard library until `run` calls `empowerment.cli.main`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import time
from pathlib import Path

#: A user's model file: objects that fail in every way loading can fail, and one good system.
USER_FILE = '''
import jax.numpy as jnp
import empowerment as emp

def needs_args(k):
    return None

def raises():
    raise RuntimeError("boom")

not_a_system = 42
wrong_gain = emp.ControlSystem(drift=lambda x, p: -x, gain=lambda x, p: jnp.ones((1, 3)), params={},
                               state_dim=2, action_dim=1)
wrong_drift = emp.ControlSystem(drift=lambda x, p: jnp.zeros(3), gain=lambda x, p: jnp.ones((2, 1)), params={},
                                state_dim=2, action_dim=1)
broken_drift = emp.ControlSystem(drift=lambda x, p: x @ jnp.ones((5, 5)), gain=lambda x, p: jnp.ones((2, 1)),
                                 params={}, state_dim=2, action_dim=1)
wrong_step = emp.DiscreteSystem(lambda x, a, w, p: jnp.concatenate([x, a]), {}, 2, 1, 1.0)
good = emp.ControlSystem(drift=lambda x, p: -x, gain=lambda x, p: jnp.ones((2, 1)), params={}, state_dim=2,
                         action_dim=1)
complex_drift = emp.ControlSystem(drift=lambda x, p: x.astype(jnp.complex128), gain=lambda x, p: jnp.ones((2, 1)),
                                  params={}, state_dim=2, action_dim=1)

def _crashing_step(x, a):
    raise RuntimeError("simulator crashed")

crashing_box = emp.BlackBoxSystem(_crashing_step, 2, 1, 0.1)

def exits():
    raise SystemExit(0)
'''

#: The scratch folder's files, by name.
FILES = {
    "user.py": USER_FILE,
    "syntax.py": "def broken(:\n",
    "exits.py": "import sys\nsys.exit(0)\n",  # a model file that ends the program as it is imported
    "generator_exit.py": "raise GeneratorExit('x')\n",
    "a_file": "x",
    # An unknown element on line 3 (an empty model) and on line 6 (after a body).
    "bad_tag.xml": "<mujoco>\n<worldbody>\n<bogus/>\n</worldbody>\n</mujoco>\n",
    "bad.xml": "<mujoco>\n<worldbody>\n<body>\n<geom type='sphere' size='0.1'/>\n</body>\n<bogus/>\n"
               "</worldbody>\n</mujoco>\n",
    "broken.xml": "<mujoco><worldbody><body><joint type='hinge'/></body></mujoco>",
}

#: Too many digits for Python's int() (4300), and beyond any float.
HUGER_INT = "1" + "0" * 5000

#: Every case is refused in about 2 s at most on the 2-core machine (most in 0.01-0.3 s: parsing,
#: a system's shapes); one that takes this long has started the work it should have refused,
#: as `--grid 2x99999999999` did (it allocated the coordinates, then ran out of memory).
REFUSED_WITHIN_S = 30.0


@dataclasses.dataclass(frozen=True)
class Case:
    """One hostile input: `argv`, the `words` its one error line contains, the `toml` text (str,
    or bytes for a file that is not UTF-8) written to `{config}`, the optional package it
    `needs`, and the user's file whose code runs first (`note`: a note line names it)."""

    kind: str
    argv: tuple[str, ...]
    words: tuple[str, ...]
    toml: str | bytes | None = None
    needs: str | None = None
    note: str | None = None

    @property
    def id(self) -> str:
        text = " ".join(a if a else "''" for a in self.argv)
        if self.toml is not None:
            toml = self.toml.decode("latin-1") if isinstance(self.toml, bytes) else self.toml
            text += " | " + (toml if len(toml) <= 50 else f"{toml[:22]}...{toml[-25:]}")
        text = text.replace("\n", "\\n")
        return text if len(text) <= 100 else text[:97] + "..."


CASES: list[Case] = []


def _add(kind, argv, *words, toml=None, needs=None, note=None):
    CASES.append(Case(kind, tuple(argv), tuple(words), toml, needs, note))


# --------------------------------------------------------------------------- value: measure flags

V = ["value", "pendulum", "--state", "0,0"]
#: What the parser says of each malformed number (a value starting with '-' that is not a
#: number is read as the next option: "expected one argument").
_PARSER_SAYS = {"-1e308": "expected one argument", "-inf": "expected one argument", "--": "expected one argument",
                "nan": "expected a finite number", "inf": "expected a finite number",
                "": "expected a number", " ": "expected a number", "x": "expected a number",
                "1,2": "expected a number", "0x10": "expected a number", "1e": "expected a number"}
#: What the library says of the numbers that parse: (words) for horizon, dt, power.
_LIBRARY_SAYS = {
    "horizon": {"1e308": ("horizon = 1e+308 s", "at most 1e+08 steps"),
                "1e-300": ("horizon = 1e-300 s", "not a whole number of steps"),
                "-1": ("horizon must be a positive finite number",),
                "0": ("horizon must be a positive finite number",)},
    "dt": {"1e308": ("dt = 1e+308 s", "not a whole number of steps"),
           "1e-300": ("dt = 1e-300 s", "at most 1e+08 steps"),
           "-1": ("dt must be a positive finite number",), "0": ("dt must be a positive finite number",)},
    "power": {"-1": ("power must be a non-negative finite number",)},  # 0, 1e-300 and 1e308 are valid budgets
}
for _flag, _said in _LIBRARY_SAYS.items():
    for _n in ("1e308", "-1e308", "1e-300", "nan", "inf", "-inf", "-1", "0", "", " ", "x", "1,2", "0x10", "1e", "--"):
        if _n in _PARSER_SAYS:
            _add("value: measure flags", V + [f"--{_flag}", _n], f"argument --{_flag}", _PARSER_SAYS[_n], "--help")
        elif _n in _said:
            _add("value: measure flags", V + [f"--{_flag}", _n], *_said[_n])
_add("value: measure flags", V + ["--dt", "-0.1"], "dt must be a positive finite number", "-0.1")
for _n, _words in [("0", ("obs_noise must be a positive finite number",)),
                   ("-1", ("obs_noise must be a positive finite number",)),
                   ("nan", ("argument --obs-noise", "expected a finite number")),
                   ("1,1;1,1", ("obs_noise is singular",)),
                   ("1,0;0", ("argument --obs-noise", "rows must have equal length")),
                   ("1;2;3", ("obs_noise must be a scalar", "(2, 2) covariance matrix", "(3, 1)")),
                   ("a", ("argument --obs-noise", "expected a number"))]:
    _add("value: measure flags", V + ["--obs-noise", _n], *_words)
for _n, _words in [("-1", ("process_noise must be a non-negative finite number",)),
                   ("nan", ("argument --process-noise", "expected a finite number")),
                   ("1,0;0,-1", ("process_noise must be a scalar", "(1, 1) covariance matrix")),
                   ("x", ("argument --process-noise", "expected a number"))]:
    _add("value: measure flags", V + ["--process-noise", _n], *_words)
for _flag, _v in [("measure", "entropy"), ("measure", "nope"), ("units", "shannons"), ("integrator", "leapfrog")]:
    _add("value: measure flags", V + [f"--{_flag}", _v], f"argument --{_flag}", f"invalid choice: '{_v}'", "--help")
_add("value: measure flags", V + ["--horizon", "0.5", "--dt", "0.003"], "horizon = 0.5 s",
     "not a whole number of steps of dt = 0.003 s")
_add("value: measure flags", V + ["--frame-skip", "0"], "argument --frame-skip", "expected a positive integer")
_add("value: measure flags", ["value", "pendulum", "--frame-skip", "10", "--state", "0,0"],
     "--frame-skip is for mujoco:MODEL and mjx:MODEL systems")

# --------------------------------------------------------------------------- value: states and systems

for _s in ("0,,0", "0,0,", ",", ""):
    _add("value: states and systems", ["value", "pendulum", "--state", _s], "argument --state", "none left out")
for _s, _n in (("0", 1), ("0,0,0", 3)):
    _add("value: states and systems", ["value", "pendulum", "--state", _s],
         "--state needs 2 comma-separated values for pendulum", f"got {_n}")
_add("value: states and systems", ["value", "pendulum", "--state", "a,b"], "argument --state",
     "expected comma-separated numbers", "--help")
for _s in ("nan,0", "inf,0", "1e309,0"):
    _add("value: states and systems", ["value", "pendulum", "--state", _s], "argument --state",
         "expected finite comma-separated numbers", "--help")
for _name, _words in [("nosuch", ("unknown SYSTEM 'nosuch'", "built-in systems")),
                      ("nosuchsystem", ("unknown SYSTEM 'nosuchsystem'",)),
                      ("missing.py:obj", ("SYSTEM file not found: missing.py",)),
                      ("a\nb.py:obj", ("SYSTEM file not found: a b.py",)),  # the newline made a space: one line
                      ("gym:CartPole-v1", ("CartPole-v1's action space Discrete(2)", "continuous actions")),
                      ("gym:NoSuchEnv-v0", ("Gymnasium environment 'NoSuchEnv-v0' cannot be made",)),
                      ("gym:", ("Gymnasium environment ''",)),
                      ("mujoco:nosuch", ("MuJoCo model file not found: 'nosuch'",)),
                      ("mujoco:{tmp}/bad_tag.xml", ("MuJoCo could not load '{tmp}/bad_tag.xml'", "'bogus', line 3")),
                      ("mujoco:{tmp}/a_file", ("MuJoCo could not load '{tmp}/a_file'", "XML parse error"))]:
    _add("value: states and systems", ["value", _name, "--state", "0,0"], *_words)
_add("value: states and systems", ["value", "mujoco:{tmp}/bad.xml", "--state", "0,0"],
     "MuJoCo could not load '{tmp}/bad.xml'", "line 6", needs="mujoco")
_add("value: states and systems", ["value", "mujoco:{tmp}/broken.xml", "--state", "0,0"],
     "MuJoCo could not load '{tmp}/broken.xml'", needs="mujoco")
_add("value: states and systems", ["value", "mujoco:pendulum", "--frame-skip", "99999999999", "--state", "0,0"],
     "frame_skip must be at most 2147483647", needs="mujoco")
_add("value: states and systems", ["value", "mujoco:" + "m" * 5000 + ".xml", "--state", "0,0"],
     "MuJoCo model file", "(5004 characters)", "File name too long", needs="mujoco")
_add("value: states and systems", ["value", "{tmp}/" + "m" * 5000 + ".py:f", "--state", "0,0"],
     "SYSTEM file", "characters)", "File name too long")
_add("control", ["control", "mjx:gym:Pendulum-v1"], "backend='mjx' needs a Gymnasium MuJoCo env", "Pendulum-v1",
     needs="mujoco.mjx")
_add("value: states and systems", ["value", "mujoco:pendulum", "--state", "0,1e200"],
     "MuJoCo found a NaN, Inf or huge value", needs="mujoco")  # and not MuJoCo's own WARNING line
for _argv, _words in [(["value"], ("the following arguments are required: SYSTEM, --state",)),
                      (["value", "pendulum"], ("the following arguments are required: --state", "--help")),
                      (["value", "--state", "0,0"], ("the following arguments are required: SYSTEM",)),
                      (["nosuchcommand"], ("argument COMMAND", "invalid choice: 'nosuchcommand'")),
                      ([], ("the following arguments are required: COMMAND",)),
                      (V + ["extra\nline"], ("unrecognized arguments: extra line",)),
                      (["value", "{tmp}/user.py:good", "--state", "0.5,0", "--dt", "0.1", "-q", "-v"],
                       ("argument --verbose/-v: not allowed with argument --quiet/-q",))]:
    _add("value: states and systems", _argv, *_words)

# --------------------------------------------------------------------------- value: a user's file that fails

_USER_SAYS = {"nothing": "user.py has no object named 'nothing'",
              "not_a_system": "user.py:not_a_system is a int, not a ControlSystem",
              "needs_args": "needs_args() must take no arguments",
              "raises": "calling raises() raised RuntimeError: boom",
              "wrong_gain": "gain g(x, params) must return shape (2, 1)",
              "wrong_drift": "drift f(x, params) must return shape (2,)",
              "broken_drift": "drift f(x, params) failed on a zero state",
              "wrong_step": "step(x, a, w, params) must return shape (2,)",
              "complex_drift": "drift f(x, params) must return real numbers",
              "crashing_box": "the black box's step(x, a) raised RuntimeError: simulator crashed",
              "exits": "calling exits() called sys.exit(0)"}
for _obj, _said in _USER_SAYS.items():
    if _obj != "wrong_step":  # with the default step and horizon
        _add("value: user files", ["value", f"{{tmp}}/user.py:{_obj}", "--state", "0,0"], _said,
             note="{tmp}/user.py")
    if _obj not in ("nothing", "not_a_system", "crashing_box", "exits"):  # with a horizon of a few steps
        window = ["--dt", "1", "--horizon", "3"] if _obj == "wrong_step" else ["--dt", "0.1", "--horizon", "0.5"]
        _add("value: user files", ["value", f"{{tmp}}/user.py:{_obj}", "--state", "0,0", *window], _said,
             note="{tmp}/user.py")
_add("value: user files", ["value", "{tmp}/syntax.py:f", "--state", "0,0"], "could not import {tmp}/syntax.py",
     "SyntaxError", note="{tmp}/syntax.py")
_add("value: user files", ["value", "{tmp}/exits.py:f", "--state", "0,0"], "could not import {tmp}/exits.py",
     "it called sys.exit(0)", note="{tmp}/exits.py")
_add("value: user files", ["value", "{tmp}/generator_exit.py:f", "--state", "0,0"],
     "could not import {tmp}/generator_exit.py: GeneratorExit: x", note="{tmp}/generator_exit.py")

# --------------------------------------------------------------------------- control

_C = ["control", "pendulum"]
for _a, _words in [
    (["--seed", "99999999999999999999"], ("argument --seed", "expected a seed in [0, 4294967295]")),
    (["--seed", "-5"], ("argument --seed", "expected a seed in [0, 4294967295]")),
    (["--seed", "1.5"], ("argument --seed", "expected an integer seed")),
    (["--duration", "1e308"], ("duration = 1e+308 s", "at most 1e+08 steps")),
    (["--duration", "-1"], ("duration must be a positive finite number",)),
    (["--duration", "0"], ("duration must be a positive finite number",)),
    (["--x0", "0"], ("--x0 needs 2 values", "got 1")),
    (["--x0", "0,,0"], ("argument --x0", "none left out")),
    (["--rule", "magic"], ("argument --rule", "invalid choice: 'magic'")),
    (["--plan-segments", "0"], ("argument --plan-segments", "expected a positive integer")),
    (["--plan-horizon", "-1"], ("plan_horizon is a setting of rule 'plan', not of rule 'parabola'",)),
    (["--rule", "plan", "--plan-horizon", "1e308"], ("plan segment", "at most 1e+08 steps")),
    (["--lookahead", "-0.1"], ("lookahead must be a non-negative finite number",)),
    (["--catch", "pid"], ("argument --catch", "invalid choice: 'pid'")),
    (["--out", ""], ("argument --out", "expected a folder, got an empty path", "--help")),
    (["--out", "{tmp}/a_file"], ("--out {tmp}/a_file exists and is not a folder",)),
    (["--duration", "30", "--out", "{tmp}/a_file/sub"], ("{tmp}/a_file/sub", "cannot be created")),
    (["--observation", "-1"], ("argument --observation", "expected non-negative state indices")),
    (["--observation", "0,x"], ("argument --observation", "expected state indices")),
    (["--horizon", "1e-300"], ("horizon = 1e-300 s", "not a whole number of steps")),
    (["--dt", "1e308"], ("dt = 1e+308 s", "not a whole number of steps")),
    (["--power", "-40"], ("power must be a non-negative finite number",)),
    (["--sim-noise", "-1"], ("sim_noise must be a non-negative finite number",)),
    (["--measure", "chaos"], ("argument --measure", "invalid choice: 'chaos'")),
    (["--plan-objective", "max"], ("argument --plan-objective", "invalid choice: 'max'")),
]:
    _add("control", _C + _a, *_words)
for _argv, _words, _needs in [
    (["control", "gym:Pendulum-v1", "--seed", "-5"], ("argument --seed",), None),
    (["control", "henon"], ("control needs a continuous-time system",), None),
    (["control", "lorenz"], ("give x0 for 'lorenz'", "no task"), None),
    (["control", "gym:Pendulum-v1", "--catch", "lqr"], ("LQR catch", "not on a Gymnasium plant"), None),
    (["control", "gym:Pendulum-v1", "--catch", "lqr", "--duration", "1"], ("catch",), "gymnasium"),
    (["control", "gym:Pendulum-v1", "--sim-noise", "0.1", "--duration", "1"], ("sim_noise must be 0",), "gymnasium"),
    (["control", "gym:CartPole-v1"], ("CartPole-v1's action space Discrete(2)", "continuous actions"), "gymnasium"),
    (["control", "mujoco:{tmp}/none.xml", "--duration", "1"], ("MuJoCo model file not found",), "mujoco"),
    (["control", "mujoco:pendulum", "--lookahead", "0.015", "--duration", "1"],
     ("lookahead = 0.015 s", "not a whole number of steps"), "mujoco"),
]:
    _add("control", _argv, *_words, needs=_needs)

# --------------------------------------------------------------------------- landscape

_L = ["landscape", "pendulum", "--out", "{tmp}/l"]
for _a, _words in [
    (["--grid", "0x0"], ("argument --grid", "expected sizes >= 2")),
    (["--grid", "1x1"], ("argument --grid", "expected sizes >= 2")),
    (["--grid", "axb"], ("argument --grid", "expected a grid like 201x201")),
    (["--grid", "-5x5"], ("argument --grid", "expected one argument")),
    (["--grid", "1000000x1000000"], ("grid 1000000x1000000 needs about", "GiB on disk")),
    (["--grid", "1000000x1000000", "--dt", "0.1"], ("grid 1000000x1000000 needs about", "GiB on disk")),
    # Before issue 18 these two began and ended "out of memory", exit 1.
    (["--grid", "2x99999999999", "--dt", "0.1"], ("grid 2x99999999999 (one block of rows) needs about",
                                                  "choose a coarser grid")),
    (["--grid", "99999999999x2", "--dt", "0.1"], ("grid 99999999999x2 (its coordinates) needs about",
                                                  "choose a coarser grid")),
    (["--grid", "3x3x3"], ("--grid gives 3 sizes for the 2 axes of --slice 0,1",)),
    # Four sizes without --slice are refused, not taken for the whole state of a 4-D system.
    (["--grid", "41x41x41x41"], ("--grid gives 4 sizes for the 2 axes of --slice 0,1",)),
    (["--slice", "0,0"], ("slice must name two or more different state indices", "got (0, 0)")),
    (["--slice", "0,5"], ("slice must name two or more different state indices", "got (0, 5)")),
    (["--slice", "0"], ("argument --slice", "expected two or more state indices")),
    (["--range=1,-1,0,1"], ("range must be lo,hi", "lo < hi")),
    (["--range=-inf,1,-1,1"], ("argument --range", "expected finite comma-separated numbers")),
    (["--range=0,1"], ("--range needs 4 values", "got 2")),
    (["--range=0,,1,2"], ("argument --range", "none left out")),
    # hi - lo overflows: said once (it was said five times before issue 18).
    (["--range=-1e308,1e308,-1e308,1e308", "--grid", "3x3", "--dt", "0.1"],
     ("range -1e+308,1e+308 is wider than a float can hold",)),
    (["--chunk", "0"], ("argument --chunk", "expected a positive integer")),
    (["--chunk", "-3"], ("argument --chunk", "expected a positive integer")),
    (["--chunk", "1e9"], ("argument --chunk", "expected a positive integer")),
    (["--trajectory", "-1"], ("argument --trajectory", "expected a number >= 0")),
    (["--trajectory", "nan"], ("argument --trajectory", "expected a finite number")),
    (["--base", "0,0,0"], ("base state needs 2 values", "got 3")),
    (["--seed", "-1"], ("argument --seed", "expected a seed in [0, 4294967295]")),
    (["--dt", "0.003"], ("horizon = 0.5 s", "not a whole number of steps of dt = 0.003 s")),
    (["--horizon", "1e308"], ("horizon = 1e+308 s", "at most 1e+08 steps")),
]:
    _add("landscape", _L + _a, *_words)
for _argv, _words in [
    (["landscape", "cart-pole", "--out", "{tmp}/l", "--grid", "41x41x41x41"],
     ("--grid gives 4 sizes for the 2 axes of --slice 0,1",)),
    # One row of 10 × 10^5 × 10^5 is 10^10 states: a block cannot be smaller than a row.
    (["landscape", "cart-pole", "--slice", "0,1,2", "--grid", "10x100000x100000", "--dt", "0.1", "--out", "{tmp}/l"],
     ("grid 10x100000x100000 (one block of rows) needs about",)),
    (["landscape", "lorenz", "--trajectory", "5", "--grid", "3x3", "--dt", "0.01", "--out", "{tmp}/l"],
     ("system 'lorenz' has no task", "--trajectory")),
    (["landscape", "pendulum", "--out", ""], ("argument --out", "expected a folder, got an empty path")),
    (["landscape", "pendulum", "--out", " "], ("argument --out", "expected a folder, got an empty path", "--help")),
    (["landscape", "pendulum", "--out", "{tmp}/a_file"], ("--out {tmp}/a_file exists and is not a folder",)),
    (["landscape", "pendulum", "--grid", "3x3", "--out", "{tmp}/a_file/sub"],
     ("{tmp}/a_file/sub", "cannot be created")),
    (["landscape", "pendulum"], ("the following arguments are required: --out",)),
]:
    _add("landscape", _argv, *_words)

# --------------------------------------------------------------------------- stability, validate, reproduce

_S = ["stability", "pendulum"]
for _a, _words in [
    (["--at", "0"], ("--at needs 2 values", "got 1")),
    (["--at", "0,,0"], ("argument --at", "none left out")),
    (["--rule", "grid"], ("rule 'grid' is piecewise constant",)),
    (["--sweep", "horizon"], ("argument --sweep", "expected NAME=V1,V2")),
    (["--sweep", "horizon="], ("argument --sweep", "expected NAME=V1,V2")),
    (["--sweep", "nosuch=1,2"], ("unknown controller setting 'nosuch'",)),
    (["--sweep", "horizon=a,b"], ("horizon must be a positive number", "'a'")),
    (["--sweep", "horizon=-1"], ("horizon must be a positive finite number",)),
    (["--sweep", "horizon=1e308"], ("horizon = 1e+308 s", "at most 1e+08 steps")),
    (["--plan-segments", "-2"], ("argument --plan-segments", "expected a positive integer")),
]:
    _add("stability", _S + _a, *_words)
for _name in ("henon", "mujoco:pendulum"):
    _add("stability", ["stability", _name], "stability needs a continuous-time JAX model")

_VA = ["validate", "pendulum", "--state", "0,0", "--dt", "0.01"]
for _a, _words in [
    (["--samples", "0"], ("argument --samples", "expected a positive integer")),
    (["--samples", "3"], ("samples must be >= 4", "got 3")),
    (["--batches", "1"], ("batches must be >= 2", "got 1")),
    (["--batches", "0"], ("argument --batches", "expected a positive integer")),
    (["--noise-paths", "0"], ("argument --noise-paths", "expected a positive integer")),
    (["--seed", "4294967296"], ("argument --seed", "expected a seed in [0, 4294967295]")),
    (["--seed", "-1"], ("argument --seed", "expected a seed in [0, 4294967295]")),
    (["--power", "0"], ("power must be > 0",)),
    (["--state", "0"], ("--state needs 2 comma-separated values", "got 1")),
]:
    _add("validate", _VA + _a, *_words)
_add("validate", ["validate", "pendulum", "--state", "0,0", "--seed", "4294967296"], "argument --seed",
     "expected a seed in [0, 4294967295]")
_add("validate", ["validate", "mujoco:pendulum", "--state", "0,0"], "the nonlinear channel check needs a JAX model")

for _argv, _words in [
    (["reproduce", "--out", ""], ("argument --out", "expected a folder, got an empty path")),
    (["reproduce", "--out", "{tmp}/a_file"], ("--out {tmp}/a_file exists and is not a folder",)),
    (["reproduce"], ("the following arguments are required: --out",)),
    (["reproduce", "--out", "{tmp}/r", "--seed", "-1"], ("argument --seed", "expected a seed in [0, 4294967295]")),
]:
    _add("reproduce", _argv, *_words)

# --------------------------------------------------------------------------- TOML settings (--config)

_CFG = ["value", "--config", "{config}"]
_P = "system = 'pendulum'\nstate = [0, 0]\n"
for _argv, _text, _words in [
    (_CFG, "bogus = 1", ("unknown setting 'bogus'",)),
    (_CFG, "[value]\nstate = 'a'", ("state: expected comma-separated numbers",)),
    (_CFG, "[value]\nmeasure = 'entropy'", ("measure must be one of", "'entropy'")),
    (_CFG, "[value]\njson = 1", ("json must be true or false",)),
    (_CFG, "state = [0, 0", ("is not valid TOML",)),
    (_CFG, "system = 'pendulum'\nstate = [0, ,0]", ("is not valid TOML", "line 2")),
    (_CFG, _P + "horizon = 100000000000000000000", ("horizon = 1e+20 s", "at most 1e+08 steps")),
    (_CFG, _P + "horizon = " + "1" * 5000, ("cannot be read as settings", "4300 digits")),
    (_CFG, f"power = {HUGER_INT}\n", ("cannot be read as settings", "4300 digits")),
    (_CFG, f"[value]\nframe-skip = {HUGER_INT}\n", ("cannot be read as settings", "4300 digits")),
    (_CFG, "system = 'pendulum'\nstate = " + "[" * 3000 + "]" * 3000, ("cannot be read as settings", "RecursionError")),
    (_CFG, "state = " + "[" * 5000 + "]" * 5000 + "\n", ("cannot be read as settings", "RecursionError")),
    (_CFG, _P + "[horizon]\na = 1", ("[horizon] is not a command",)),
    (_CFG, _P + "horizon = true", ("horizon: expected a number", "'True'")),
    (_CFG, _P + "horizon = 1979-05-27", ("horizon: expected a number", "'1979-05-27'")),
    (_CFG, _P + "horizon = nan", ("horizon: expected a finite number",)),
    (_CFG, _P + "dt = -inf", ("dt: expected a finite number",)),
    (_CFG, "system = ['pendulum']\nstate = [0, 0]", ("system takes one value, not a list",)),
    # A relative SYSTEM path in a config file is taken from the file's folder.
    (_CFG, "system = 'nosuch.py:obj'\nstate = [0, 0]", ("SYSTEM file not found: {tmp}/nosuch.py",)),
    (_CFG, "[control]\nstate = [0, 0]", ("the following arguments are required: SYSTEM, --state",)),
    (_CFG, b"\xff\xfe not utf-8", ("is not valid TOML (UTF-8)", "can't decode byte 0xff")),
    (["value", "pendulum", "--state", "0,0", "--config", "{config}"], b"\xff\xfe", ("is not valid TOML (UTF-8)",)),
    (["value", "--config", "{config}", "--state", "0,0"], "system = 'pendulum'\n[horizon]\na = 1",
     ("[horizon] is not a command",)),
    (["value", "--config", "{config}", "--state", "0,0"], "system = 'pendulum'\nhorizon = 100000000000000000000",
     ("horizon = 1e+20 s", "at most 1e+08 steps")),
    (["landscape", "--config", "{config}"], "[landscape]\nsystem = 'pendulum'\nout = [1, 2]",
     ("out takes one value, not a list",)),
    (["landscape", "--config", "{config}"], "[landscape]\nsystem = 'pendulum'\nout = {a = 1}",
     ("out must be a value, not a table",)),
    (["landscape", "--config", "{config}"], "[landscape]\nsystem = 'pendulum'\nout = ''",
     ("out: expected a folder, got an empty path",)),
    (["landscape", "--config", "{config}"], "[landscape]\nsystem = 'pendulum'\nout = 'x'\ngrid = [0, 0]",
     ("grid: expected sizes >= 2",)),
    (["control", "--config", "{config}"], "[control]\nsystem = 'pendulum'\nseed = -5",
     ("seed: expected a seed in [0, 4294967295]",)),
    (["control", "--config", "{config}"], "[control]\nsystem = 'pendulum'\nseed = 1e3",
     ("seed: expected an integer seed",)),
    (["control", "--config", "{config}"], "[control]\nsystem = 'pendulum'\nforce = 'yes'",
     ("force must be true or false",)),
    (["control", "--config", "{config}"], "[control]\nsweep = 'x'", ("unknown setting 'sweep' for this command",)),
    (["stability", "--config", "{config}"], "[stability]\nsystem = 'pendulum'\nsweep = 'horizon=1,2'",
     ("sweep must be a list of strings",)),
    (["stability", "--config", "{config}"], "[stability]\nsystem = 'pendulum'\nsweep = [1, 2]",
     ("sweep must be a list of strings",)),
    # `system` at the top level is skipped by `systems`; in its own table it is an error.
    (["systems", "--config", "{config}"], '[systems]\nsystem = "pendulum"\n',
     ("unknown setting 'system' for this command",)),
]:
    _add("TOML config", _argv, *_words, toml=_text)
_BAD = ["value", "pendulum", "--state", "0,0", "--config", "{config}"]
for _text, _words in [("bogus = 1", ("unknown setting 'bogus'",)),
                      ("[value]\nstate = 'a'", ("state: expected comma-separated numbers",)),
                      ("[value]\nmeasure = 'entropy'", ("measure must be one of",)),
                      ("[value]\njson = 1", ("json must be true or false",)),
                      ("state = [0, 0", ("is not valid TOML",))]:
    _add("TOML config", _BAD, *_words, toml=_text)
for _argv, _words in [
    (["value", "--config", "{tmp}/none.toml"], ("--config file not found: {tmp}/none.toml",)),
    (["value", "pendulum", "--state", "0,0", "--config", "{tmp}/none.toml"], ("--config file not found",)),
    (["value", "--config", "{tmp}"], ("--config {tmp} cannot be read: Is a directory",)),
    (["value", "pendulum", "--state", "0,0", "--config", "{tmp}"], ("cannot be read",)),
    (["value", "--config", "."], ("--config . cannot be read",)),
    (["value", "--config", ""], ("--config . cannot be read",)),  # Path('') is the current folder
    # --config without its value (the fuzz found these: a traceback once).
    (["value", "--config"], ("argument --config", "expected one argument")),
    (["value", "pendulum", "--state", "0,0", "--config"], ("argument --config", "expected one argument")),
    (["systems", "--config", "--json"], ("argument --config", "expected one argument")),
    (["systems", "--conf"], ("argument --config", "expected one argument")),
]:
    _add("TOML config", _argv, *_words)

# --------------------------------------------------------------------------- numbers that make nonsense (issue 23)

for _argv, _words in [
    # A plant noise that swamps the state in one step (it once reported "upright at 1.00 s" from 1e149 rad).
    (["control", "pendulum", "--sim-noise", "1e300"], ("sim_noise = 1e+300", "no digit of the state survives")),
    (["control", "pendulum", "--sim-noise", "1e300", "--json"], ("sim_noise = 1e+300",)),
    # A start whose angle float64 cannot place within the goal tolerance (it once printed NaN in --json).
    (["control", "pendulum", "--x0", "1e308,1e308", "--json"], ("x0 = [1e+308, 1e+308]", "link angle beyond")),
    (["control", "double-pendulum", "--x0", "0,1e16,0,0"], ("x0 = [0.0, 1e+16, 0.0, 0.0]", "link angle beyond")),
    # The same observation-noise validator for every command (a variance whose reciprocal overflows).
    (["value", "pendulum", "--state", "0,0", "--obs-noise", "1e-320"], ("obs_noise", "too small to invert")),
    (["control", "pendulum", "--obs-noise", "1e-320"], ("obs_noise", "too small to invert")),
    (["stability", "pendulum", "--obs-noise", "1e-320"], ("obs_noise", "too small to invert")),
    # --at must be an equilibrium; an overflowing one says so.
    (["stability", "pendulum", "--at", "1,0"], ("--at = (1, 0) is not an equilibrium of pendulum",
                                                "relative residual 1.56 > 1e-05")),
    (["stability", "double-pendulum", "--at", "1,0,0,0"], ("--at = (1, 0, 0, 0) is not an equilibrium",
                                                           "relative residual")),
    (["stability", "pendulum", "--at", "1e308,1e308"], ("is not an equilibrium", "the dynamics overflow there")),
    (["stability", "pendulum", "--sweep", "horizon=0.5", "--sweep", "horizon=1"],
     ("--sweep horizon is given twice", "horizon=0.5 and horizon=1")),
    # Sample counts that cannot fit in memory, refused before anything is traced.
    (_VA + ["--samples", "99999999999999999999"], ("samples = 99999999999999999999", "GiB per batch",
                                                   "lower samples")),
    (_VA + ["--process-noise", "1", "--noise-paths", "99999999999"], ("noise_paths = 99999999999",
                                                                      "GiB per batch")),
    # A negative number list after its flag: say how to write it.
    (["value", "pendulum", "--state", "-1,0"], ("argument --state: expected one argument", "write --state=-1,0")),
    (["control", "pendulum", "--x0", "-1,0"], ("argument --x0", "write --x0=-1,0")),
    (["stability", "pendulum", "--at", "-3.14,0"], ("argument --at", "write --at=-3.14,0")),
    (["landscape", "pendulum", "--out", "{tmp}/l", "--base", "-1,0"], ("argument --base", "write --base=-1,0")),
    (["value", "--config", "{tmp}/fifo"], ("--config {tmp}/fifo is not a regular file",)),
    (["value", "--config", "/dev/zero"], ("--config /dev/zero is not a regular file",)),
]:
    _add("numbers that make nonsense", _argv, *_words)
for _argv, _text, _words in [
    (_CFG, _P + "obs-noise = 1\nobs_noise = 2\n", ("'obs-noise' and 'obs_noise' in the top level are the same setting",)),
    (_CFG, _P + "[value]\nobs_noise = 1\nobs-noise = 2\n", ("'obs_noise' and 'obs-noise' in [value]",)),
    (_CFG, _P + "config = 'other.toml'\n", ("'config' in the top level", "cannot name another")),
    (_CFG, _P + "[value]\nconfig = 'other.toml'\n", ("'config' in [value]", "cannot name another")),
    (_CFG, "#" * (2**20 + 1), ("is larger than 1 MiB",)),
]:
    _add("numbers that make nonsense", _argv, *_words, toml=_text)

KINDS = tuple(dict.fromkeys(c.kind for c in CASES))

# --------------------------------------------------------------------------- running a case

#: Flags that take no value (for `key`).
_NO_VALUE = {"--json", "--force", "--quiet", "-q", "--verbose", "-v", "--no-progress", "--quick", "--wait"}


def key(case: Case):
    """What makes two cases the same: the command, its positional words and its (flag, value)
    pairs in any order, a fresh --out folder's name not counted, and the settings file's text."""
    words, pairs, i, argv = [], [], 0, list(case.argv)
    while i < len(argv):
        t = argv[i]
        if t.startswith("-") and "=" not in t and t not in _NO_VALUE and i + 1 < len(argv) \
                and not argv[i + 1].startswith("--"):
            value = argv[i + 1]
            if t == "--out" and value.strip() and not value.startswith("{tmp}/a_file"):
                value = "a fresh folder"
            pairs.append((t, value))
            i += 2
        else:
            (pairs.append((t, None)) if t.startswith("-") else words.append(t))
            i += 1
    return tuple(words), tuple(sorted(pairs)), case.toml


#: Named pipes made in the scratch folder (a --config that would wait for a writer for ever).
FIFOS = ("fifo",)


def prepare(tmp: Path) -> None:
    """Write `FILES` into the scratch folder `tmp`, and make `FIFOS` (where the OS has them)."""
    for name, text in FILES.items():
        (tmp / name).write_text(text)
    for name in FIFOS:
        if hasattr(os, "mkfifo"):
            os.mkfifo(tmp / name)


def _fill(text: str, tmp: Path) -> str:
    return text.replace("{config}", str(tmp / "c.toml")).replace("{tmp}", str(tmp))


def _paths(tmp: Path) -> set[str]:
    return {str(p.relative_to(tmp)) for p in tmp.rglob("*")}


@dataclasses.dataclass(frozen=True)
class Outcome:
    rc: int
    stderr: str
    written: tuple[str, ...]  # paths that appeared in the scratch folder
    seconds: float


def run(case: Case, tmp: Path) -> Outcome:
    """Run `case` through `empowerment.cli.main` in this process, in the prepared folder `tmp`
    (also the working directory, so relative paths land there too)."""
    from empowerment.cli import main

    if case.toml is not None:
        (tmp / "c.toml").write_bytes(case.toml if isinstance(case.toml, bytes) else case.toml.encode())
    before = _paths(tmp)
    err, cwd = io.StringIO(), os.getcwd()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        os.chdir(tmp)
        try:
            rc = main([_fill(a, tmp) for a in case.argv])
        except BaseException as exc:  # noqa: BLE001 - anything escaping main is a failure to report
            rc = -1
            print(f"escaped main: {type(exc).__name__}: {exc}", file=err)
        finally:
            os.chdir(cwd)
    seconds = time.perf_counter() - start
    return Outcome(rc, err.getvalue(), tuple(sorted(_paths(tmp) - before)), seconds)


def problems(case: Case, outcome: Outcome, tmp: Path) -> list[str]:
    """What is wrong with how `case` was refused; empty when it was handled cleanly."""
    out = []
    lines = outcome.stderr.splitlines()
    notes = [line for line in lines if line.startswith("empowerment: running the code of")]
    errors = [line for line in lines if line not in notes]
    if outcome.rc != 2:
        out.append(f"exit code {outcome.rc}, not 2")
    if len(errors) != 1 or not outcome.stderr.endswith("\n"):
        out.append(f"{len(errors)} error lines, not one")
    if "Traceback" in outcome.stderr or "usage:" in outcome.stderr:
        out.append("a traceback or a usage block")
    if any(not line.startswith("empowerment") for line in errors):
        out.append("an error line that does not start with 'empowerment'")
    expected = [] if case.note is None else [_fill(case.note, tmp)]
    if [n.split("running the code of ")[1].split(" to load")[0] for n in notes] != expected:
        out.append(f"notes {notes}, expected one naming {expected}" if expected else f"unexpected notes {notes}")
    error = errors[-1] if errors else ""
    missing = [w for w in (_fill(w, tmp) for w in case.words) if w not in error]
    if missing:
        out.append(f"the error does not say {missing}")
    if outcome.written:
        out.append(f"wrote {list(outcome.written)}")
    if outcome.seconds > REFUSED_WITHIN_S:
        out.append(f"took {outcome.seconds:.0f} s to refuse")
    return out
