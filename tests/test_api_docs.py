"""Every public function and class documents each of its arguments (as python-control's
docstring test does), and no module reaches into another module's private names."""

import ast
import inspect
import re
from pathlib import Path

import pytest

import empowerment as emp
from empowerment import catch, control, controller, measure_spec, planner, stability, systems

SRC = Path(emp.__file__).resolve().parent
#: The package-private modules (`_checks.py`, `systems/_base.py`, ...): importable by name.
PRIVATE_MODULES = {p.stem for p in SRC.rglob("_*.py") if not p.stem.startswith("__")}


def _public_callables():
    seen = {}
    for module in (emp, systems, control, controller, measure_spec, catch, planner, stability):
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__.startswith("empowerment"):
                seen[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return sorted(seen.items())


def _parameters(obj):
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):  # pragma: no cover - builtins
        return []
    skip = {"self", "cls"}
    return [p.name for p in sig.parameters.values()
            if p.name not in skip and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


@pytest.mark.parametrize("qualname, obj", _public_callables())
def test_public_callable_documents_every_argument(qualname, obj):
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj) and obj.__init__ is not object.__init__ and obj.__init__.__doc__:
        doc += "\n" + inspect.getdoc(obj.__init__)
    assert doc.strip(), f"{qualname} has no docstring"
    missing = [p for p in _parameters(obj) if not re.search(rf"`{re.escape(p)}`", doc)]
    assert not missing, f"{qualname} does not document {missing} (write each as `name` in its docstring)"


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
