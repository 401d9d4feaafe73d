"""The package's public names, as its documentation and the tests of it read them.

The public names are ``rrr_analysis.__all__`` and ``rrr_analysis.optimal.__all__`` (a name
in both is public under ``rrr_analysis``).  A public constant's *home* is the module whose
source assigns it, where its ``#:`` comment is: the API reference documents it there.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect

__all__ = ["public_objects", "is_constant", "constant_home"]

_SPACES = ("rrr_analysis", "rrr_analysis.optimal")


def public_objects() -> list:
    """``(public path, object)`` of every public name, once each, in ``__all__`` order."""
    seen, out = set(), []
    for space_name in _SPACES:
        space = importlib.import_module(space_name)
        for name in space.__all__:
            obj = getattr(space, name)
            if id(obj) not in seen:
                seen.add(id(obj))
                out.append((f"{space_name}.{name}", obj))
    return out


def is_constant(obj) -> bool:
    """A public name that is neither a class nor a function."""
    return not (inspect.isclass(obj) or inspect.isfunction(obj))


def constant_home(public_path: str) -> str:
    """``module.NAME`` where the constant at ``public_path`` is assigned: followed from the
    module that exports it through its ``from .x import NAME`` lines."""
    space_name, _, name = public_path.rpartition(".")
    if space_name == "rrr_analysis":
        from . import _EXPORTS

        module = next(importlib.import_module(m, "rrr_analysis").__name__
                      for m, names in _EXPORTS.items() if name in names)
    else:
        module = space_name
    for _ in range(10):  # a chain of re-exports, never a cycle
        mod = importlib.import_module(module)
        source = inspect.getsource(mod)
        tree = ast.parse(source)
        for node in tree.body:
            targets = (node.targets if isinstance(node, ast.Assign)
                       else [node.target] if isinstance(node, ast.AnnAssign) else [])
            if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                return f"{module}.{name}"
        imports = [node for node in tree.body if isinstance(node, ast.ImportFrom)
                   and any(alias.name == name for alias in node.names)]
        if not imports:
            break
        node = imports[0]
        module = importlib.util.resolve_name("." * node.level + (node.module or ""),
                                             mod.__package__)
    raise LookupError(f"{public_path}: no module assigns it")
