"""Code fingerprints for cache keys: what the code does, not how it is written up.

A cached result may be reused only by the same code. Hashing source text would make every
docstring or comment edit a new key (and once tempted the project to keep prose out of
modules, or to hash slices of a file). The fingerprint here is the SHA-256 of each module's
abstract syntax tree with its documentation removed:

* comments and blank lines are not in the tree at all;
* docstrings, and any other bare string statement (a no-op at run time), are dropped;
* positions (line and column numbers) are left out of ``ast.dump``.

Everything that can change a result stays: names, constants (string constants in
expressions too), operators and the order of statements. The tree's shape depends on the
Python version, which is therefore part of :func:`code_fingerprint`.

Which modules: :func:`import_closure` follows the imports (at any depth of the code, so a
function-level import counts) from a pipeline's root modules to every module of the named
top-level packages they reach, so a key cannot miss a module that a hand-kept list forgot.
A package's ``__init__`` imported from inside the package (``from . import __version__``) is
included but its own imports are not followed: it re-exports, and would otherwise make
every module of the package a dependency of every other. Imported from outside (``import
flowdata`` then ``flowdata.load``), it is the public facade, and its imports are followed.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import sys
from collections.abc import Iterable
from pathlib import Path

__all__ = ["source_fingerprint", "module_fingerprint", "code_fingerprint",
           "import_closure"]


def _is_bare_string(node: ast.AST) -> bool:
    return (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str))


class _Undocument(ast.NodeTransformer):
    """Removes bare string statements (docstrings among them) from every statement list."""

    def generic_visit(self, node):
        super().generic_visit(node)
        for field in ("body", "orelse", "finalbody"):
            stmts = getattr(node, field, None)
            if isinstance(stmts, list) and stmts and isinstance(stmts[0], ast.stmt):
                kept = [s for s in stmts if not _is_bare_string(s)]
                if not kept and field == "body" and not isinstance(node, ast.Module):
                    kept = [ast.Pass()]  # a body of only a docstring does nothing
                setattr(node, field, kept)
        return node


def source_fingerprint(source: str) -> str:
    """SHA-256 (hex) of the syntax tree of ``source`` without docstrings, comments and
    positions; raises SyntaxError on code that does not parse."""
    tree = _Undocument().visit(ast.parse(source))
    return hashlib.sha256(ast.dump(tree, annotate_fields=True).encode()).hexdigest()


def _module_files(name: str) -> list[tuple[str, Path]]:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        raise ValueError(f"module {name!r} is not importable (no source to fingerprint)")
    origin = Path(spec.origin)
    if spec.submodule_search_locations:  # a package: every module under it
        root = origin.parent
        return [(f"{name}/{p.relative_to(root).as_posix()}", p)
                for p in sorted(root.rglob("*.py"))]
    return [(name, origin)]


@functools.cache
def module_fingerprint(name: str) -> str:
    """SHA-256 (hex) over the undocumented syntax trees of module ``name`` (a package: of
    every ``.py`` file under it, with its relative path); computed once per process."""
    h = hashlib.sha256()
    for label, path in _module_files(name):
        h.update(label.encode() + b"\0" + source_fingerprint(path.read_text()).encode() + b"\0")
    return h.hexdigest()


def code_fingerprint(modules: Iterable[str]) -> str:
    """SHA-256 (hex) of the fingerprints of ``modules`` (dotted names; order does not
    matter) and of the Python version (major.minor) that parsed them."""
    h = hashlib.sha256(f"python {sys.version_info[0]}.{sys.version_info[1]}\0".encode())
    for name in sorted(set(modules)):
        h.update(name.encode() + b"\0" + module_fingerprint(name).encode() + b"\0")
    return h.hexdigest()


def _imported(name: str, path: Path, is_package: bool) -> set[str]:
    """Dotted names of the modules that module ``name`` (file ``path``) imports; for
    ``from X import y`` both X and X.y (y may be a submodule; :func:`import_closure` keeps
    only names that are modules)."""
    package = name if is_package else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)
    return found


def import_closure(roots: Iterable[str], packages: Iterable[str]) -> tuple[str, ...]:
    """The modules of the top-level ``packages`` that ``roots`` import, directly or through
    each other, with the roots themselves (sorted dotted names; module docstring)."""
    packages = set(packages)
    roots = tuple(roots)
    seen: set[str] = set()
    followed: set[str] = set()
    stack = [(name, None) for name in roots]
    while stack:
        name, importer = stack.pop()
        if name.split(".")[0] not in packages:
            continue
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):  # a name imported from a module, not a module
            spec = None
        if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
            continue
        seen.add(name)
        is_package = bool(spec.submodule_search_locations)
        inside = importer is not None and importer.startswith(name + ".")
        if name in followed or (is_package and inside):
            continue  # done, or a package's __init__ seen from inside: it only re-exports
        followed.add(name)
        stack.extend((m, name) for m in _imported(name, Path(spec.origin), is_package))
    return tuple(sorted(seen))
