"""The public API's documentation and types, checked.

- Every public function and class names each of its arguments in its docstring (as
  python-control's docstring test does).
- Its docstring has an `**Arguments:**` section (a Markdown list naming every argument) and,
  for a function that returns something, a `**Returns:**` section; every function exported
  in `empowerment.__all__` also has an `**Example:**`, and every example in the public API
  runs.
- Every public function annotates each parameter and its return, with names that resolve.
- No module reaches into another module's private names.

"Public" is `__all__` where a module has one, else every function and class it defines under
a name without a leading underscore.
"""

import ast
import inspect
import re
import textwrap
import typing
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment import (
    catch,
    control,
    controller,
    host_control,
    learn,
    loading,
    measure_spec,
    nonlinear,
    planner,
    rules,
    stability,
    systems,
    trajectory,
)
from empowerment.adapters import gym as gym_adapter
from empowerment.adapters import mjx as mjx_adapter
from empowerment.adapters import mujoco as mujoco_adapter

SRC = Path(emp.__file__).resolve().parent
#: The package-private modules (`_checks.py`, `systems/_base.py`, ...): importable by name.
PRIVATE_MODULES = {p.stem for p in SRC.rglob("_*.py") if not p.stem.startswith("__")}

#: The modules whose public functions and classes are checked. The adapters are imported
#: without their optional extras (gymnasium and mujoco are imported only when a function runs).
MODULES = (emp, systems, control, controller, measure_spec, catch, planner, rules, stability, nonlinear, host_control,
           loading, trajectory, gym_adapter, mujoco_adapter, mjx_adapter, learn)


def _public_names(module):
    names = getattr(module, "__all__", None)
    if names is not None:
        return names
    return [name for name, obj in vars(module).items()
            if not name.startswith("_") and getattr(obj, "__module__", None) == module.__name__]


def _public_callables(modules=MODULES):
    seen = {}
    for module in modules:
        for name in _public_names(module):
            obj = getattr(module, name)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__.startswith("empowerment"):
                seen[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return sorted(seen.items())


PUBLIC = _public_callables()
#: What `import empowerment as emp` exports: each of these functions also needs an example.
EXPORTED = _public_callables((emp,))
EXPORTED_FUNCTIONS = [(q, obj) for q, obj in EXPORTED if inspect.isfunction(obj)]
PUBLIC_FUNCTIONS = [(q, obj) for q, obj in PUBLIC if inspect.isfunction(obj)]


def _parameters(obj, variadic=False):
    """The names of the arguments a caller passes (`self`/`cls` left out; `*args` and
    `**kwargs` only with `variadic`); a NamedTuple's are its fields."""
    if _is_namedtuple(obj):
        return list(obj._fields)
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):  # pragma: no cover - builtins
        return []
    skip = {"self", "cls"}
    return [p.name for p in sig.parameters.values()
            if p.name not in skip and (variadic or p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD))]


def _names(text: str, name: str) -> bool:
    """Whether `text` names the argument `name` in backticks: `name`, `*name`, `**name`, or a
    call such as `step(x, a) -> x'` for a callable argument."""
    return re.search(rf"`(\*{{1,2}})?{re.escape(name)}[`(]", text) is not None


def _is_namedtuple(obj) -> bool:
    return inspect.isclass(obj) and issubclass(obj, tuple) and hasattr(obj, "_fields")


def _doc(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj) and obj.__init__ is not object.__init__ and obj.__init__.__doc__:
        doc += "\n" + inspect.getdoc(obj.__init__)
    return doc


@pytest.mark.parametrize("qualname, obj", PUBLIC)
def test_public_callable_documents_every_argument(qualname, obj):
    doc = _doc(obj)
    assert doc.strip(), f"{qualname} has no docstring"
    missing = [p for p in _parameters(obj) if not _names(doc, p)]
    assert not missing, f"{qualname} does not document {missing} (write each as `name` in its docstring)"


# ---------------------------------------------------------------------------- sections

#: A section heading: `**Arguments:**`, `**Returns:**`, `**Example:**` at the start of a line.
#: (Bold run-in headings that end in a full stop, like `**Linearization.**`, are prose.)
HEADING = re.compile(r"^\*\*([A-Z][a-z]+):\*\*", re.MULTILINE)


def _section(doc: str, name: str) -> str | None:
    """The text of the `**name:**` section (up to the next heading), or None if absent."""
    headings = list(HEADING.finditer(doc))
    for i, m in enumerate(headings):
        if m.group(1) == name:
            end = headings[i + 1].start() if i + 1 < len(headings) else len(doc)
            return doc[m.end():end]
    return None


def _returns_something(fn) -> bool:
    """False only for a function annotated `-> None` (the annotations are strings here:
    every module uses `from __future__ import annotations`)."""
    ret = inspect.signature(fn).return_annotation
    return ret not in (None, "None", type(None))


def _exemption(obj) -> str | None:
    """Why a public class needs no `**Arguments:**` section, or None if it needs one.

    - A NamedTuple is a record (`WaterFilling`, `Stability`, a system's parameters, ...): its
      docstring names each field (`test_public_callable_documents_every_argument`), in a list
      or in a sentence.
    - An abstract class (`DiscreteBase`) is never constructed itself.
    - A class whose constructor takes no named arguments (the exceptions: a message) has
      nothing to list.

    A class's constructor (a dataclass's generated `__init__`) is documented in the class's
    own docstring, so the class docstring holds the section."""
    if not inspect.isclass(obj):
        return None
    if _is_namedtuple(obj):
        return "NamedTuple"
    if inspect.isabstract(obj):
        return "abstract"
    if not _parameters(obj, variadic=True) or issubclass(obj, BaseException):
        return "no arguments"
    return None


#: The callables that take arguments and are not exempt.
WITH_ARGUMENTS = [(q, obj) for q, obj in PUBLIC if _exemption(obj) is None and _parameters(obj, variadic=True)]
#: The functions that return something.
WITH_RETURNS = [(q, obj) for q, obj in PUBLIC_FUNCTIONS if _returns_something(obj)]


@pytest.mark.parametrize("qualname, obj", WITH_ARGUMENTS)
def test_public_callable_has_an_arguments_section(qualname, obj):
    params = _parameters(obj, variadic=True)
    section = _section(_doc(obj), "Arguments")
    assert section is not None, f"{qualname} has no **Arguments:** section"
    assert re.match(r"\n\n- `", section), (f"{qualname}: **Arguments:** must stand alone on its line, followed by "
                                           "a blank line and a Markdown list (- `name`: meaning [units])")
    missing = [p for p in params if not _names(section, p)]
    assert not missing, f"{qualname}: the **Arguments:** section does not name {missing}"


def test_the_section_checks_reach_the_api():
    # A guard on the filters above: functions, dataclasses and the system classes are checked;
    # only records, exceptions and the abstract base are exempt.
    with_arguments = {obj for _, obj in WITH_ARGUMENTS}
    for obj in (emp.generalized_empowerment, emp.landscape, emp.MeasureSpec, emp.ControlSystem, emp.DiscreteSystem,
                emp.BlackBoxSystem, control.Controller, control.run, gym_adapter.matching_model):
        assert obj in with_arguments, obj
    assert {obj for _, obj in WITH_RETURNS} >= {emp.empowerment, emp.systems.names, control.run}
    exempt = {obj for _, obj in PUBLIC if _exemption(obj) is not None}
    assert exempt >= {emp.WaterFilling, emp.EmpowermentError, systems.DiscreteBase}
    assert all(_is_namedtuple(obj) or issubclass(obj, BaseException) or inspect.isabstract(obj) for obj in exempt)


@pytest.mark.parametrize("qualname, obj", WITH_RETURNS)
def test_public_function_documents_its_return_value(qualname, obj):
    section = _section(_doc(obj), "Returns")
    assert section is not None and section.strip(), f"{qualname} returns something but has no **Returns:** section"


@pytest.mark.parametrize("qualname, obj", EXPORTED_FUNCTIONS)
def test_exported_function_has_an_example(qualname, obj):
    assert _example(obj) is not None, f"{qualname} is exported by empowerment but has no **Example:** section"


# ---------------------------------------------------------------------------- examples

def _example(obj) -> str | None:
    """The code of the `**Example:**` section: the block indented by 4 spaces after it."""
    section = _section(_doc(obj), "Example")
    if section is None:
        return None
    code = []
    for line in section.split("\n")[1:]:
        if line.strip() and not line.startswith("    "):
            break  # the end of the indented block
        code.append(line)
    code = textwrap.dedent("\n".join(code)).strip("\n")
    return code or None


EXAMPLES = [(q, obj) for q, obj in PUBLIC if _example(obj) is not None]


def test_examples_are_found():
    # Every exported function has one (checked above); the runner below must see them all.
    assert len(EXAMPLES) >= len(EXPORTED_FUNCTIONS)


@pytest.mark.parametrize("qualname, obj", EXAMPLES)
def test_example_runs(qualname, obj):
    assert re.match(r"\n\n    \S", _section(_doc(obj), "Example")), (
        f"{qualname}: **Example:** must stand alone on its line, followed by a blank line and the code "
        "indented by 4 spaces")
    code = _example(obj)
    assert not code.lstrip().startswith(">>>"), f"{qualname}: write the example as plain code, not a doctest"
    # JAX's backend is running before any example does, so `use_cpu_cores()` in its example
    # cannot change the device count under the rest of the suite.
    jax.devices()
    assert jax.config.jax_enable_x64, "the examples assume float64 (tests/conftest.py enables it)"
    namespace = {"__name__": f"example:{qualname}", "np": np, "jax": jax, "jnp": jnp, "emp": emp}
    exec(compile(code, f"<example of {qualname}>", "exec"), namespace)


# ---------------------------------------------------------------------------- type hints

#: The public classes, by name: where a module imports a class for type checkers only (under
#: `if TYPE_CHECKING:`, to break an import cycle: `planner` names `controller.Controller`, and
#: `controller` imports `planner`), its hints resolve against these.
PUBLIC_CLASSES = {obj.__name__: obj for _, obj in PUBLIC if inspect.isclass(obj)}


@pytest.mark.parametrize("qualname, obj", PUBLIC_FUNCTIONS)
def test_public_function_is_annotated(qualname, obj):
    sig = inspect.signature(obj)
    unannotated = [p.name for p in sig.parameters.values() if p.annotation is inspect.Parameter.empty]
    assert not unannotated, f"{qualname}: parameters without a type hint: {unannotated}"
    assert sig.return_annotation is not inspect.Signature.empty, f"{qualname} has no return type hint"
    # The hints are strings (`from __future__ import annotations`); they must name things that
    # exist in the function's module (or are public classes, see above), so that tools and
    # `typing.get_type_hints` can read them.
    typing.get_type_hints(obj, globalns={**PUBLIC_CLASSES, **obj.__globals__})


def test_the_package_is_marked_typed():
    assert (SRC / "py.typed").is_file()


# ---------------------------------------------------------------------------- private names

def _private_uses(path: Path):
    """(line, text) of each `from m import _name` and each `alias._name` where `alias` is an
    imported module or name, in one source file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    imported = {alias.asname or alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, (ast.Import, ast.ImportFrom)) for alias in node.names}

    def private(name):
        return name.startswith("_") and not name.startswith("__") and name not in PRIVATE_MODULES

    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if private(alias.name):
                    yield node.lineno, f"from {'.' * node.level}{node.module or ''} import {alias.name}"
        elif isinstance(node, ast.Attribute) and private(node.attr) and isinstance(node.value, ast.Name) \
                and node.value.id in imported and f"{node.value.id}.{node.attr}" not in DOCUMENTED_UNDERSCORE:
            yield node.lineno, f"{node.value.id}.{node.attr}"


#: Standard-library functions whose documented name starts with an underscore.
DOCUMENTED_UNDERSCORE = {"os._exit"}


def test_no_module_uses_another_modules_private_names():
    # Package-private modules (`_checks`, `systems._base`) may be imported; the underscore names
    # in them, or in any other module, may not be reached from outside their module.
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        if "jax._src" in path.read_text(encoding="utf-8"):
            offenders.append(f"{path.relative_to(SRC)} imports jax._src")
        offenders += [f"{path.relative_to(SRC)}:{line}: {text}" for line, text in _private_uses(path)]
    assert not offenders, "\n".join(offenders)
