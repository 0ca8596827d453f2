"""Fuzz tests (hypothesis) of the command line: every command's parser, the TOML settings
loader, and `main` end to end on cheap commands.

The property throughout: bad input is a `UsageError`, printed as one line with exit code 2,
never another exception and never a traceback. Concretely

- `build_parser().parse_args(argv)` returns a namespace or raises `UsageError` whose message
  is one line; a namespace holds only finite numbers and allowed choices;
- `config_defaults(path, command)` on any file returns `{command: values}` or raises a
  one-line `UsageError`; its values, as parser defaults, parse or give a `UsageError` again;
- `main(argv)` returns 0 or 2, and on 2 stderr is exactly one line without "Traceback".

Inputs that hit a bug this fuzz found (a bare `--config`, a TOML integer of 5000 digits, arrays
nested 5000 deep, a newline inside an argument) are cases of the one table of malformed input,
`tests/hostile_cases.py`, run by `test_cli_and_errors.py::test_hostile_input_is_one_line_exit_2`.
"""

import argparse
import math

from hypothesis import HealthCheck, example, given, settings
from hypothesis import event as _event
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from empowerment.cli import COMMANDS, OPTIONS, UsageError, build_parser, config_defaults, main

FUZZ = settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])

HUGE_INT = "9" * 400  # beyond a float: float() gives inf
# Python refuses int() of strings over 4300 digits with ValueError; argparse turns that into
# a usage error on the command line (in TOML it was a bug: a case of tests/hostile_cases.py).
HUGER_INT = "1" + "0" * 5000

# ------------------------------------------------------------------------------ value strategies

numbers = st.one_of(
    st.floats().map(repr),  # every float incl. nan, inf, -0.0, 5e-324, 1.7976931348623157e+308
    st.integers(-(10**30), 10**30).map(str),
    st.sampled_from(["0", "-0", "-0.0", "+0", "1e308", "-1e308", "1e309", "1e-308", "5e-324", "nan", "NaN",
                     "-nan", "inf", "-inf", "Infinity", "1", "2", "0.5", "1.5", "-1", "0x10", "1_000", "1e3",
                     "１２", "١٢٣", "½", HUGE_INT, "-" + HUGE_INT, HUGER_INT]),
)
#: Words that must never start with "-": argparse reads such tokens as options (covered below).
words = st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=12).map(lambda s: s.lstrip("-"))
lists = st.lists(numbers, min_size=0, max_size=5).map(",".join)
matrices = st.lists(st.lists(numbers, min_size=0, max_size=3).map(",".join), min_size=0, max_size=3).map(";".join)
specials = st.sampled_from([
    "", " ", ",", ",,", "1,", ",1", "1,,2", "0,0", "0,0,0", "0,0,0,0", "-1,0", "1,0;0,1", "1;2", "1,2;3", ";",
    "1,0;0,1;", "1x1", "2x2", "201x201", "2×3", "3,3", "0x0", "0,1", "1,0", "0,0", "5,-1", "horizon=0.5,1",
    "power=1,40", "measure=kicked-cef", "power=nan", "=", "a=", "=1", "a=1,,2", "horizon=1e308", "pendulum",
    "cart-pole", "double-pendulum", "lorenz", "henon", "empowerment", "kicked-cef", "controlled-lyapunov", "rk4",
    "euler", "nats", "bits", "plan", "grid", "parabola", "gradient", "sum", "end", "lqr", "/dev/null", ".", "/",
    "runs/x", "x.py:obj", "gym:", "true", "π", "💥", "a b", "--", "-", "-x", "--nope", "---",
])
values = st.one_of(numbers, words, lists, matrices, specials,
                   st.sampled_from(sorted({c for opts in OPTIONS.values() for o in opts if o.choices
                                           for c in o.choices})))


finite = st.floats(allow_nan=False, allow_infinity=False)
small = st.floats(-10, 10, allow_nan=False)
positive = st.floats(1e-6, 1e6)


def good_values(option):
    """Values the option's parser should accept (some are still refused: a 0 where a positive
    number belongs, a grid too fine for memory, ...), by the option's type and choices."""
    kind = getattr(option.type, "__name__", None)
    if option.choices is not None:
        return st.sampled_from(option.choices)
    if kind in ("number", "nonnegative"):
        return st.one_of(positive, finite).map(repr)
    if kind == "floats":
        return st.lists(small, min_size=1, max_size=4).map(lambda xs: ",".join(map(repr, xs)))
    if kind == "noise":
        return st.one_of(positive.map(repr), st.just("1,0;0,1"), st.just("2"))
    if kind in ("positive_int", "seed", "int"):
        return st.integers(0, 2**32 - 1).map(str)
    if kind in ("indices", "axes"):
        return st.lists(st.integers(0, 3), min_size=1, max_size=3).map(lambda xs: ",".join(map(str, xs)))
    if kind == "grid":
        return st.tuples(st.integers(2, 300), st.integers(2, 300)).map(lambda t: f"{t[0]}x{t[1]}")
    if kind == "folder":
        return st.sampled_from(["runs/x", "out", "a b/c", "π"])
    if kind == "sweep":
        return st.sampled_from(["horizon=0.5,1", "power=1,40", "measure=kicked-cef,empowerment", "rule=grid"])
    return words


def _space_or_equals(flag, v):
    """`--flag v`, or `--flag=v` for a value argparse would take for an option ('-1,0')."""
    return [f"{flag}={v}"] if v.startswith("-") else [flag, v]


def option_tokens(option, clean=False):
    """Command-line tokens for one option. Clean: a plausible value in either argparse form.
    Otherwise also any value, the value left out, a value after a flag that takes none, an
    abbreviation of the flag (which may be ambiguous)."""
    flag = f"--{option.name}"
    if option.kind == "flag":
        return st.just([flag]) if clean else st.one_of(st.just([flag]), values.map(lambda v: [f"{flag}={v}"]))
    good = good_values(option)
    if clean:
        return good.map(lambda v: _space_or_equals(flag, v))
    v = st.one_of(good, values)
    return st.one_of(
        v.map(lambda v: _space_or_equals(flag, v)),
        v.map(lambda v: [flag, v]),  # a value like '-1,0' here is read as an option: a usage error
        st.just([flag]),  # the value left out: the next token (or none) is taken for it
        v.map(lambda v: [flag[:max(3, len(flag) - 2)], v]),
    )


extra_tokens = st.one_of(
    st.sampled_from(["--nope", "--", "-", "-x", "--=1", "--json", "--force", "---", "-1", "-0", "-inf"]).map(
        lambda t: [t]),
    values.map(lambda v: [v]),  # a stray positional argument
    st.just(["--config"]).flatmap(lambda t: values.map(lambda v: t + [v])),
)


@st.composite
def command_lines(draw, commands=tuple(COMMANDS)):
    """A command line; half of them clean (plausible values only, so that many parse), half
    with junk anywhere."""
    clean = draw(st.booleans())
    command = draw(st.sampled_from(commands))
    argv = [command]
    positional = [o for o in OPTIONS[command] if o.kind == "positional"]
    if positional and (clean or draw(st.integers(0, 4))):
        argv.append(draw(st.sampled_from(["pendulum", "cart-pole", "x.py:obj"]) if clean else
                         st.one_of(st.sampled_from(["pendulum", "x.py:obj"]), words)))
    others = [o for o in OPTIONS[command] if o.kind != "positional"]
    chosen = [o for o in others if o.required and (clean or draw(st.integers(0, 4)))]  # usually given
    chosen += draw(st.lists(st.sampled_from(others), max_size=6)) if others else []
    for option in draw(st.permutations(chosen)):
        argv += draw(option_tokens(option, clean))
    if clean:
        return argv
    for extra in draw(st.lists(extra_tokens, min_size=1, max_size=2)) if draw(st.booleans()) else []:
        at = draw(st.integers(1, len(argv)))  # anywhere after argv[0], the command
        argv[at:at] = extra
    if draw(st.integers(0, 9)) == 0:  # sometimes a junk first word instead of a command
        argv[0] = draw(st.one_of(words, st.sampled_from(["", "valu", "Value", "--json", "-", "--"])))
    return argv


def event(label: str):
    """hypothesis.event (the share of each outcome, with --hypothesis-show-statistics); a no-op
    in the plain tests below."""
    try:
        _event(label)
    except InvalidArgument:
        pass


def _finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    return True


def check_usage_error(exc: UsageError):
    msg = str(exc)
    assert msg and "\n" not in msg, f"a usage error must be one line, got {msg!r}"


def check_namespace(ns, defaults: dict | None = None):
    assert isinstance(ns, argparse.Namespace) and ns.command in COMMANDS
    command = ns.command
    given = (defaults or {}).get(command, {})
    for o in OPTIONS[command]:
        value = getattr(ns, o.dest)
        # Numbers reach the library finite (nan and inf are refused at the parser).
        assert _finite(value), f"--{o.name} parsed to a non-finite {value!r}"
        if o.choices is not None and value is not None and o.dest not in given:
            assert value in o.choices or value == o.default, f"--{o.name} = {value!r} is not a choice"


def parse_outcome(argv, defaults=None):
    """'usage' for a UsageError, the namespace otherwise; any other exception propagates."""
    try:
        ns = build_parser(defaults).parse_args(argv)
    except UsageError as exc:
        check_usage_error(exc)
        event("usage error")
        return "usage"
    check_namespace(ns, defaults)
    event(f"parsed {ns.command}")
    return ns


# ------------------------------------------------------------------------------ the parser

@FUZZ
@given(command_lines())
@example(["value", "pendulum", "--state", "1e308,-0"])
@example(["value", "pendulum", "--state", "nan,0"])
@example(["value", "pendulum", "--state=-1,0", "--power", HUGE_INT])
@example(["value", "pendulum", "--state", "0,0", "--obs-noise", "1;2"])
@example(["value", "pendulum", "--state", "0,0", "--frame-skip", HUGER_INT])
@example(["landscape", "pendulum", "--out", "o", "--grid", HUGER_INT])
@example(["landscape", "pendulum", "--out", "o", "--slice", "0," + HUGER_INT])
@example(["stability", "pendulum", "--sweep", "horizon=" + HUGE_INT])
@example(["stability", "pendulum", "--sweep", "horizon=" + HUGER_INT])
@example(["control", "pendulum", "--seed", HUGER_INT])
@example(["control", "pendulum", "--seed", "-1"])
@example(["control", "pendulum", "--observation", "0,-1"])
@example(["control", "pendulum", "--out", ""])
@example(["reproduce", "--out", " "])
@example(["systems", "--json=yes"])
@example(["value", "pendulum", "--state", "0.0", "--measure=--"])  # argparse gave measure = []
@example(["value", "pendulum", "--state=--"])
@example([])
def test_every_command_line_parses_or_is_one_usage_line(argv):
    parse_outcome(argv)


# ------------------------------------------------------------------------------ the TOML loader

def toml_string(s: str) -> str:
    """A TOML basic string (escapes only what TOML requires)."""
    out = s.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in out) + '"'


# Integers stay under 4300 digits and st.recursive below nests at most 8 levels: past those,
# tomllib raises ValueError and RecursionError (both cases of tests/hostile_cases.py).
toml_scalars = st.one_of(
    st.integers(-(2**63), 2**63 - 1).map(str),  # TOML's 64-bit range
    st.sampled_from(["0", "-0", "+0", "9223372036854775808", "99999999999999999999999999", HUGE_INT,
                     "0x10", "0o17", "0b101", "1_000"]),  # past 64 bits tomllib still accepts them
    st.floats(allow_nan=False, allow_infinity=False).map(repr).filter(lambda r: "e" in r or "." in r),
    st.sampled_from(["1e308", "-1e308", "1e400", "-0.0", "nan", "+nan", "-nan", "inf", "-inf", "5e-324", "1.5"]),
    st.sampled_from(["true", "false", "1979-05-27", "07:32:00", "1979-05-27T07:32:00Z", "1979-05-27 07:32:00.999"]),
    st.one_of(words, specials, lists, matrices, numbers).map(toml_string),
)
toml_values = st.recursive(
    toml_scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
        st.lists(st.tuples(st.sampled_from(["a", "b", "state", "x"]), inner), max_size=2).map(
            lambda kv: "{" + ", ".join(f"{k} = {v}" for k, v in dict(kv).items()) + "}"),
    ),
    max_leaves=8,
)
any_option_name = st.sampled_from(sorted({n for opts in OPTIONS.values() for o in opts
                                          for n in (o.name, o.dest)} | {"config"}))
toml_keys = st.one_of(any_option_name, any_option_name, st.sampled_from(["typo", "State", "obs noise", "φ"]).map(
    toml_string), st.just("state.x"))


def good_toml(option):
    """A TOML value of the right type for the option (a few still refused, like a 0 count)."""
    kind = getattr(option.type, "__name__", None)
    if option.kind == "flag":
        return st.sampled_from(["true", "false"])
    if option.kind == "positional":
        return st.sampled_from(['"pendulum"', '"cart-pole"', '"x.py:obj"'])
    if option.choices is not None:
        return st.sampled_from(option.choices).map(toml_string)
    floats_ = st.floats(1e-6, 1e6).map(repr)
    if kind in ("number", "nonnegative"):
        return st.one_of(floats_, st.integers(0, 100).map(str))
    if kind == "floats":
        return st.lists(floats_, min_size=1, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]")
    if kind == "noise":
        return st.one_of(floats_, st.just("[[1.0, 0.0], [0.0, 1.0]]"), st.just('"1,0;0,1"'))
    if kind in ("positive_int", "seed", "int"):
        return st.integers(0, 2**32 - 1).map(str)
    if kind in ("indices", "axes"):
        return st.lists(st.integers(0, 3), min_size=1, max_size=3).map(lambda xs: "[" + ", ".join(map(str, xs)) + "]")
    if kind == "grid":
        return st.sampled_from(["[3, 3]", '"21x21"', "[2, 5]"])
    if kind == "folder":
        return st.sampled_from(['"runs/x"', '"out"'])
    if kind == "sweep":
        return st.sampled_from(['["horizon=0.5,1"]', '["power=1,40", "rule=grid"]', "[]"])
    return toml_values


@st.composite
def toml_files(draw, command):
    """Text of a TOML file: top-level keys, then tables (the command's and others).

    Half the files are clean: only the command's own options, with values of the right type,
    so that many load. The others mix in any option of any command, typos, values of any type,
    other tables, and sometimes a broken line."""
    clean = draw(st.booleans())
    own = [o for o in OPTIONS[command]]

    def body():
        lines, seen = [], set()
        for _ in range(draw(st.integers(0, 4))):
            if own and (clean or draw(st.booleans())):
                o = draw(st.sampled_from(own))
                key = draw(st.sampled_from([o.name, o.dest]))
                value = draw(good_toml(o) if clean else st.one_of(good_toml(o), toml_values))
            else:
                key, value = draw(toml_keys), draw(toml_values)
            if key not in seen:  # a duplicate key is invalid TOML (that case is below)
                seen.add(key)
                lines.append(f"{key} = {value}")
        return lines

    lines = body()
    tables = [f"[{command}]"] if clean else [f"[{command}]", "[control]", "[other]", f"[{command}.sub]",
                                              f"[[{command}]]"]
    for table in draw(st.lists(st.sampled_from(tables), max_size=1 if clean else 2, unique=True)):
        lines.append(table)
        lines += body()
    text = "\n".join(lines) + "\n"
    if not clean and draw(st.integers(0, 3)) == 0:  # broken: a line cut short, a stray token, a duplicate
        text += draw(st.sampled_from(["state = ", "= 1", "[", "[value", "power = 1\npower = 2", "x = [1,", "'",
                                      "json = True", "seed = 01", "a = 1979-13-45", '"unterminated']))
    return text


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(st.sampled_from(tuple(COMMANDS)).flatmap(lambda c: st.tuples(st.just(c), toml_files(c))))
@example(("value", '[value]\nstate = [1e308, -0.0]\nobs-noise = [[1, 0], [0, 1]]\n'))
@example(("value", '[value]\nobs-noise = [[1, 2], [3]]\n'))
@example(("value", 'state = 1979-05-27\n'))
@example(("value", '[value]\nsystem = {a = 1}\n'))
@example(("value", 'value = 3\n'))
@example(("value", '[[value]]\nstate = [0, 0]\n'))
@example(("landscape", 'out = ["runs", "x"]\n'))
@example(("landscape", 'out = true\ngrid = [3, 3]\nslice = [0, 1]\n'))
@example(("control", 'seed = 1e3\nx0 = []\n'))
@example(("control", f'seed = {HUGE_INT}\n'))
@example(("stability", 'sweep = "horizon=1"\n'))
@example(("stability", 'sweep = ["horizon=0.5,1", 3]\n'))
@example(("systems", 'json = "yes"\n'))
@example(("systems", 'typo = 1\n'))
def test_every_toml_file_loads_or_is_one_usage_line(tmp_path, case):
    command, text = case
    path = tmp_path / "settings.toml"
    path.write_text(text, encoding="utf-8")
    try:
        defaults = config_defaults(path, command)
    except UsageError as exc:
        check_usage_error(exc)
        event("loader: usage error")
        return
    event("loader: values")
    assert set(defaults) == {command}
    dests = {o.dest for o in OPTIONS[command]}
    assert set(defaults[command]) <= dests
    # The loaded values as parser defaults: the command with what the file leaves out parses,
    # or is a usage error (a value the file gave that the parser refuses).
    argv = [command]
    for o in OPTIONS[command]:
        if o.dest not in defaults[command]:
            if o.kind == "positional":
                argv.append("pendulum")
            elif o.required:
                argv += [f"--{o.name}", {"state": "0,0", "out": "runs/x"}.get(o.dest, "1")]
    parse_outcome(argv, defaults)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=40))
@example(b"\xff\xfe")
@example(b"state = \"\xc3\x28\"")
@example(b"\x00")
def test_arbitrary_bytes_as_settings_file(tmp_path, data):
    path = tmp_path / "settings.toml"
    path.write_bytes(data)
    try:
        config_defaults(path, "value")
    except UsageError as exc:
        check_usage_error(exc)


# ------------------------------------------------------------------------------ main, end to end

def check_main(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    # 1 is an OSError, MemoryError or an "internal error" (an exception of ours, caught by main):
    # none of them should come from these command lines.
    assert rc in (0, 2), (argv, rc, err)
    assert "Traceback" not in err and "Traceback" not in out
    if rc == 2:
        assert err.count("\n") == 1 and err.endswith("\n"), (argv, err)
        assert err.startswith("empowerment")
        event(f"exit 2: {err.split(':')[0]}")  # which stage refused it: parsing, or the command
    else:
        event("exit 0")
    return rc


def mostly(valid, invalid):
    """Three times in four a valid value, else an invalid one (refused in one line)."""
    return st.one_of(st.sampled_from(valid), st.sampled_from(valid), st.sampled_from(valid), st.sampled_from(invalid))


# Cheap flags for `value`: Δt >= 0.05 s and t_e <= 0.5 s, at most 10 steps to compile; everything
# else is random, invalid values included (each must be refused in one line, before any work).
cheap_dt = mostly(["0.1", "0.05", "0.25", "0.5"], ["1e308", "1e-300", "0", "-0", "-0.1", "nan", "inf", "", "x",
                                                 HUGE_INT])
cheap_horizon = mostly(["0.5", "0.1", "0.2", "0.5", "0.25"], ["0.3", "0", "-1", "1e-300", "nan", "", "0.5,0.5"])
value_flags = {
    "state": st.one_of(mostly(["0,0", "3.14159,0", "-1,2.5", "0,-0", "1e-300,-0", "1e3,1e3"],
                              ["0,0,0", "1e308,0", "-1e308,1e308", "0", "", "nan,0", "1,,2"]), lists),
    "measure": st.one_of(mostly(["empowerment", "kicked-cef", "controlled-lyapunov"], ["generalized", "Empowerment"]),
                         words),
    "integrator": mostly(["rk4", "euler"], ["RK4", ""]),
    "power": st.one_of(mostly(["0", "-0", "1e-300", "1", "40", "1e300", "1e308"], ["-1", HUGE_INT, "nan"]), numbers),
    "obs-noise": st.one_of(mostly(["1", "1e-300", "1e300", "1e308", "1,0;0,1", "2,1;1,2", "1,0;0,1e300",
                                   "1e-300,0;0,1e-300"],
                                  ["0", "-1", "1,2;2,1", "1;2", "1,2,3", "1,0,0;0,1,0;0,0,1", "1,0;0", "nan,0;0,1",
                                   "1,0;0,0"]), numbers),
    "process-noise": st.one_of(mostly(["0", "1", "1e-300", "1e300", "1e308", "1", "2"],
                                      ["-1", "1;1", "1,0;0,1", "0,0;0,0", "1,2"]), numbers),
    "units": mostly(["nats", "bits"], ["", "Bits"]),
    "frame-skip": st.sampled_from(["1", "10", "0", "-1", HUGER_INT]),  # never for pendulum: always refused
}


CLEAN_VALUE = {
    "state": ["0,0", "3.14159,0", "-1,2.5", "0,-0", "1e-300,-0", "1e3,1e3", "1e6,-1e6"],
    "measure": ["empowerment", "kicked-cef", "controlled-lyapunov"],
    "integrator": ["rk4", "euler"],
    "power": ["0", "-0", "1e-300", "1", "40", "1e300", "1e308"],
    "obs-noise": ["1", "1e-300", "1e300", "1e308", "1,0;0,1", "2,1;1,2", "1,0;0,1e300", "1e-300,0;0,1e-300"],
    "process-noise": ["0", "1", "1e-300", "1e300", "1e308", "2"],
    "units": ["nats", "bits"],
}
#: (Δt, t_e) pairs with t_e/Δt a whole number of steps, at most 10.
CLEAN_WINDOWS = [("0.1", "0.5"), ("0.1", "0.1"), ("0.05", "0.5"), ("0.25", "0.5"), ("0.5", "0.5"), ("0.1", "0.3")]


@st.composite
def clean_value_lines(draw):
    """The pendulum (or the cart-pole, with a 4-state) with valid flags only, so that the measure
    is computed, at extreme values too (P = 1e308, noise 1e-300, states of 1e6)."""
    system = draw(st.sampled_from(["pendulum", "pendulum", "cart-pole"]))
    dt, horizon = draw(st.sampled_from(CLEAN_WINDOWS))
    state = draw(st.sampled_from(CLEAN_VALUE["state"]))
    if system == "cart-pole":
        state = f"{state},0,0"
    argv = ["value", system, "--dt", dt, "--horizon", horizon, f"--state={state}"]
    for name in draw(st.lists(st.sampled_from(sorted(CLEAN_VALUE.keys() - {"state"})), max_size=4, unique=True)):
        value = draw(st.sampled_from(CLEAN_VALUE[name]))
        if system == "cart-pole" and ";" in value:
            continue  # a 2x2 covariance is for the pendulum's two observed components
        argv.append(f"--{name}={value}")
    return argv + (["--json"] if draw(st.booleans()) else [])


@st.composite
def random_value_lines(draw):
    """Mostly valid values, each flag sometimes invalid: the line must then be refused in one line."""
    system = draw(mostly(["pendulum", "pendulum", "pendulum", "cart-pole", "henon"],
                         ["nosuch", "x.py:obj", "pendulum.py:system"]))
    argv = ["value", system, "--dt", draw(cheap_dt), "--horizon", draw(cheap_horizon)]
    if draw(st.integers(0, 9)):
        argv.append(f"--state={draw(value_flags['state'])}")
    names = sorted(value_flags.keys() - {"state", "frame-skip"})
    if draw(st.integers(0, 9)) == 0:
        names.append("frame-skip")
    for name in draw(st.lists(st.sampled_from(names), max_size=4, unique=True)):
        argv.append(f"--{name}={draw(value_flags[name])}")  # '=' form: values may start with '-'
    if draw(st.booleans()):
        argv.append("--json")
    return argv


_MAIN_CHECKS = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]


# Each computed value compiles its own program (~1.5 s): ten of them, the extremes among them.
@settings(max_examples=8, deadline=None, suppress_health_check=_MAIN_CHECKS)
@given(argv=clean_value_lines())
@example(argv=["value", "pendulum", "--dt", "0.1", "--horizon", "0.5", "--state", "1e308,0", "--json"])
@example(argv=["value", "pendulum", "--dt", "0.1", "--horizon", "0.5", "--state", "0,0", "--process-noise=1e308"])
def test_value_command_with_valid_flags_returns_0_or_one_usage_line(capsys, argv):
    check_main(argv, capsys)


@settings(max_examples=40, deadline=None, suppress_health_check=_MAIN_CHECKS)
@given(argv=random_value_lines())
@example(argv=["value", "pendulum", "--dt", "0.1", "--horizon", "0.5", "--state", "0,0", "--obs-noise=1;2"])
@example(argv=["value", "pendulum", "--dt", "0.1", "--horizon", "0.5", "--state", "0,0", "--obs-noise=1,2,3"])
@example(argv=["value", "pendulum", "--dt", "1e-300", "--horizon", "0.5", "--state", "0,0"])
@example(argv=["value", "pendulum", "--dt", "0.1", "--horizon", "0.5", "--state", "0,0", "--frame-skip=10"])
def test_value_command_with_random_flags_returns_0_or_one_usage_line(capsys, argv):
    check_main(argv, capsys)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(st.sampled_from(["--json", "--json=1", "--config", "--nope", "-", "--", "--js"]), words),
                max_size=3).filter(lambda t: not (t and t[-1] == "--config")  # a case of tests/hostile_cases.py
                                   and not any(a == "--config" and b.startswith("-") for a, b in zip(t, t[1:]))))
@example([])
@example(["--json"])
@example(["--config", "/dev/null"])
def test_systems_command_returns_0_or_one_usage_line(capsys, tail):
    check_main(["systems", *tail], capsys)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(toml_files("systems"), st.booleans())
def test_systems_command_with_a_random_settings_file(tmp_path, capsys, text, json_flag):
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    check_main(["systems", "--config", str(path), *(["--json"] if json_flag else [])], capsys)


@settings(max_examples=300, deadline=None, suppress_health_check=_MAIN_CHECKS)
@given(argv=command_lines())
def test_command_lines_the_parser_refuses_are_one_line_from_main(capsys, argv):
    # Only lines the parser refuses run through main, so no command runs: every one must be exit
    # 2 with one line (this also covers main's --config pre-parser on random lines).
    if parse_outcome(argv) != "usage":
        return
    assert check_main(argv, capsys) == 2
