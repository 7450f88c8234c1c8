"""The whole package stays Python 3.8-compatible (ROS Noetic's interpreter; setup.py: python_requires >=3.8),
also the modules test/unit never imports (qrreader.ros runs on Noetic too). tools/py38.sh runs this file on
3.8, where compile() rejects 3.9+ syntax; the AST checks catch what 3.8 would only fail at run time."""
import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "qrreader"
FILES = sorted(SRC.rglob("*.py"))
BUILTIN_GENERICS = {"list", "dict", "tuple", "set", "frozenset", "type"}
# 3.9+ library calls, by attribute name (str.removeprefix/removesuffix, functools.cache, math.lcm, ...)
NEW_ATTRS = {"removeprefix", "removesuffix", "lcm", "is_relative_to", "with_stem", "randbytes", "bit_count",
             "pairwise", "to_thread"}


def has_future_annotations(tree):
    return any(isinstance(n, ast.ImportFrom) and n.module == "__future__" and
               any(a.name == "annotations" for a in n.names) for n in tree.body)


def annotations(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            args = node.args.posonlyargs + node.args.args + node.args.kwonlyargs + \
                [a for a in (node.args.vararg, node.args.kwarg) if a]
            yield from (a.annotation for a in args if a.annotation is not None)
            if node.returns is not None:
                yield node.returns
        elif isinstance(node, ast.AnnAssign):
            yield node.annotation


def new_style(expr):
    """list[int], dict[str, X], X | None: evaluated at definition time, a TypeError on 3.8."""
    for n in ast.walk(expr):
        if isinstance(n, ast.Subscript) and isinstance(n.value, ast.Name) and n.value.id in BUILTIN_GENERICS:
            return True
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.BitOr):
            return True
    return False


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_module_is_py38_compatible(path):
    source = path.read_text()
    tree = compile(source, str(path), "exec", ast.PyCF_ONLY_AST)   # on 3.8: rejects match, (with ...), etc.
    problems = []
    if not has_future_annotations(tree):
        problems += [f"line {a.lineno}: 3.9+ annotation without `from __future__ import annotations`"
                     for a in annotations(tree) if new_style(a)]
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in NEW_ATTRS:
            problems.append(f"line {node.lineno}: .{node.attr} is Python 3.9+")
        if (isinstance(node, ast.Attribute) and node.attr == "cache" and isinstance(node.value, ast.Name)
                and node.value.id == "functools") or (isinstance(node, ast.ImportFrom) and
                                                       node.module == "functools" and
                                                       any(a.name == "cache" for a in node.names)):
            problems.append(f"line {node.lineno}: functools.cache is Python 3.9+ (lru_cache(maxsize=None))")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "zip" and \
                any(k.arg == "strict" for k in node.keywords):
            problems.append(f"line {node.lineno}: zip(strict=) is Python 3.10+")
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.BitOr) and \
                all(isinstance(s, ast.Dict) for s in (node.left, node.right)):
            problems.append(f"line {node.lineno}: dict | dict is Python 3.9+")
    assert problems == []


def test_the_checks_can_fail():
    bad = ast.parse("def f(x: list[int]) -> int | None:\n    return 'a'.removeprefix('b')\n")
    assert any(new_style(a) for a in annotations(bad))
    assert any(isinstance(n, ast.Attribute) and n.attr in NEW_ATTRS for n in ast.walk(bad))
