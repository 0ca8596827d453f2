"""A Griffe extension for this site: two fixes to docstrings as the API pages render them.

The API pages are read from the source (Griffe's static analysis), which keeps the signatures
as written and leaves builtins' docstrings out. Two things the source alone gets wrong:

1. A few docstrings are finished by a decorator when the module is imported: the named
   measures of `empowerment.measures` share one argument list, put in place of the word
   ARGUMENTS. A function whose imported `__doc__` differs from its source docstring gets the
   imported one.
2. In a Markdown table row a `|` separates cells, also inside `$...$` (Markdown splits the row
   before the maths is read): `$|a| \\le 1$` would cut the row in two. In table rows, a `|`
   inside inline maths becomes `\\vert` (and `\\|` becomes `\\Vert`), which renders the same.
"""

from __future__ import annotations

import importlib
import inspect
import re

import griffe

_INLINE_MATH = re.compile(r"(?<!\$)\$(?!\$)[^$\n]+\$")


def _pipes_in_table_maths(text: str) -> str:
    def fix(match):
        return match.group(0).replace("\\|", "\\Vert ").replace("|", "\\vert ")

    return "\n".join(_INLINE_MATH.sub(fix, line) if line.lstrip().startswith("|") else line
                     for line in text.split("\n"))


def _replace(obj: griffe.Object, text: str) -> None:
    old = obj.docstring
    obj.docstring = griffe.Docstring(text, lineno=old.lineno, endlineno=old.endlineno, parent=obj,
                                     parser=old.parser, parser_options=old.parser_options)


def _runtime_doc(func: griffe.Function) -> str | None:
    if func.parent is None or not func.parent.is_module or not func.path.startswith("empowerment."):
        return None
    try:
        obj = getattr(importlib.import_module(func.parent.path), func.name)
    except (ImportError, AttributeError):  # e.g. an optional extra that is not installed
        return None
    return inspect.getdoc(obj)


class DocstringFixes(griffe.Extension):
    """Take a function's docstring as imported where it differs; keep table rows whole."""

    def _fix(self, obj: griffe.Object) -> None:
        if obj.docstring is None:
            return
        text = obj.docstring.value
        if isinstance(obj, griffe.Function):
            text = _runtime_doc(obj) or text
        text = _pipes_in_table_maths(text)
        if text != obj.docstring.value:
            _replace(obj, text)

    def on_module(self, *, mod: griffe.Module, loader: griffe.GriffeLoader, **kwargs) -> None:
        self._fix(mod)

    def on_class(self, *, cls: griffe.Class, loader: griffe.GriffeLoader, **kwargs) -> None:
        self._fix(cls)

    def on_function(self, *, func: griffe.Function, loader: griffe.GriffeLoader, **kwargs) -> None:
        self._fix(func)

    def on_attribute(self, *, attr: griffe.Attribute, loader: griffe.GriffeLoader, **kwargs) -> None:
        self._fix(attr)
