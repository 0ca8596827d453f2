"""The package's structure as the Layout table of docs/development.md states it.

The table lists every module (or sub-package) of `src/empowerment/` once, in layer order. A
module may import only the modules listed before it (data flows one way); a sub-package is one
unit, free inside. The package root re-exports and is imported by none of its modules. Checked
on the source (every `import`, at module level or inside a function), so a lazy import cannot
hide a cycle. Also: where decision rules and measure windows are named (only in their own
types), and the size limits a reader can hold in mind.
"""

import ast
import re
import sys
from pathlib import Path

import pytest

from empowerment.measures import MEASURES, GeneralizedWindow
from empowerment.rules import RULES

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "empowerment"
MAX_FUNCTION_LINES, MAX_MODULE_LINES = 80, 600


def layout_order() -> list[str]:
    """The units of the Layout table (docs/development.md, section "Layout") in order: `name.py` or
    `name/`."""
    section = (ROOT / "docs" / "development.md").read_text(encoding="utf-8").split("\n## Layout\n", 1)[1]
    section = section.split("\n## ", 1)[0]
    units = []
    for line in section.splitlines():
        cells = line.split("|")
        if len(cells) > 3 and not set(cells[2].strip()) <= {"-"} and cells[2].strip() != "module":
            units += re.findall(r"`([A-Za-z_][\w]*(?:\.py|/))`", cells[2])
    return units


def unit_of(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return f"{rel.parts[0]}/" if len(rel.parts) > 1 else rel.name


def sources() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def imported_units(path: Path) -> set[str]:
    """The units `path` imports (absolute `empowerment...` or relative), "" for the root."""
    rel = path.relative_to(PACKAGE).with_suffix("")
    package = list(rel.parts[:-1])  # the package a relative import starts from
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1] if node.level > 1 else package
                parts = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "empowerment":
                parts = node.module.split(".")[1:]
            else:
                continue
            targets = [parts + [alias.name] for alias in node.names] if not parts else [parts]
        elif isinstance(node, ast.Import):
            targets = [a.name.split(".")[1:] for a in node.names if a.name.split(".")[0] == "empowerment"]
        for parts in targets:
            if not parts:
                found.add("")
            elif (PACKAGE / parts[0]).is_dir():
                found.add(f"{parts[0]}/")
            elif (PACKAGE / f"{parts[0]}.py").is_file():
                found.add(f"{parts[0]}.py")
            else:  # a name imported from the root package (`from empowerment import x`)
                found.add("")
    return found


def test_the_layout_table_lists_every_module_once():
    listed = layout_order()
    present = {unit_of(p) for p in sources()} - {"__init__.py"}
    assert len(listed) == len(set(listed)), f"listed twice: {sorted({u for u in listed if listed.count(u) > 1})}"
    assert set(listed) == present, (f"in the table but not in src/: {sorted(set(listed) - present)}; "
                                    f"in src/ but not in the table: {sorted(present - set(listed))}")


def test_imports_only_go_up_the_layout_table():
    rank = {unit: i for i, unit in enumerate(layout_order())}
    wrong = []
    for path in sources():
        unit = unit_of(path)
        if unit == "__init__.py":
            continue
        for target in imported_units(path) - {unit}:
            if target == "":
                wrong.append(f"{path.relative_to(PACKAGE)} imports the package root")
            elif target in rank and rank[target] > rank[unit]:
                wrong.append(f"{path.relative_to(PACKAGE)} ({unit}) imports {target}, listed below it")
    assert not wrong, "\n".join(wrong)


def test_the_import_check_sees_upward_and_lazy_imports(tmp_path, monkeypatch):
    # The checker itself: an upward import inside a function and a root import are both found.
    fake = tmp_path / "empowerment"
    (fake / "sub").mkdir(parents=True)
    (fake / "sub" / "x.py").write_text("def f():\n    from ..cli import main\n    import empowerment\n")
    (fake / "cli").mkdir()
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    assert imported_units(fake / "sub" / "x.py") == {"cli/", ""}


NAMES = {*RULES, *MEASURES, GeneralizedWindow.name}
#: The types that own the names: each rule's class, each measure's window.
OWNERS = {"rules.py", "measures.py"}


def _name_comparisons(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        for side in (node.left, *node.comparators):
            values = side.elts if isinstance(side, (ast.Tuple, ast.List, ast.Set)) else [side]
            if any(isinstance(v, ast.Constant) and v.value in NAMES for v in values):
                out.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {ast.unparse(node)}")
    return out


def test_rules_and_measures_are_compared_by_name_only_in_their_own_types():
    found = [line for path in sources() if path.name not in OWNERS for line in _name_comparisons(path)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_modules_and_functions_stay_small(path):
    text = path.read_text()
    assert len(text.splitlines()) <= MAX_MODULE_LINES
    long = [f"{node.name} ({node.end_lineno - node.lineno + 1} lines)" for node in ast.walk(ast.parse(text))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"over {MAX_FUNCTION_LINES} lines: {', '.join(long)}"
