"""Functions over a length limit and functions with many parameters, as markdown tables.

A code-size check, not a timing: it reads the package's sources with :mod:`ast`
(nothing is imported or run) and prints two tables — every function or method
longer than ``--lines`` lines (first line of the ``def`` to its last line,
decorators and docstring included) and every one taking more than
``--params`` parameters (positional, keyword-only, ``*args`` and ``**kwargs``
each count one; ``self`` / ``cls`` do not) — plus the totals.

Usage::

    python benchmarks/function_sizes.py [--root bayes_sfc] [--lines 60] [--params 8]
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path


def _params(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = fn.args
    names = [p.arg for p in (*a.posonlyargs, *a.args)]
    n = len(names) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)
    if names and names[0] in ("self", "cls"):
        n -= 1
    return n


def functions(root: Path):
    """Yield ``(path, qualified name, first line, lines, parameters)`` for every function below ``root``."""
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))

        def walk(node, prefix=""):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    name = f"{prefix}{child.name}"
                    first = min([child.lineno, *(d.lineno for d in child.decorator_list)])
                    yield path, name, child.lineno, child.end_lineno - first + 1, _params(child)
                    yield from walk(child, f"{name}.")
                elif isinstance(child, ast.ClassDef):
                    yield from walk(child, f"{prefix}{child.name}.")

        yield from walk(tree)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(Path(__file__).resolve().parents[1] / "bayes_sfc"))
    ap.add_argument("--lines", type=int, default=60)
    ap.add_argument("--params", type=int, default=8)
    args = ap.parse_args(argv)
    root = Path(args.root)
    rows = list(functions(root))
    long = sorted((r for r in rows if r[3] > args.lines), key=lambda r: -r[3])
    many = sorted((r for r in rows if r[4] > args.params), key=lambda r: -r[4])

    def rel(p: Path) -> str:
        return p.relative_to(root.parent).as_posix()

    print(f"## Functions over {args.lines} lines ({len(long)} of {len(rows)})\n")
    print("| function | file:line | lines | parameters |\n|---|---|---:|---:|")
    for p, name, line, n, k in long:
        print(f"| `{name}` | {rel(p)}:{line} | {n} | {k} |")
    print(f"\n## Functions with more than {args.params} parameters ({len(many)} of {len(rows)})\n")
    print("| function | file:line | parameters | lines |\n|---|---|---:|---:|")
    for p, name, line, n, k in many:
        print(f"| `{name}` | {rel(p)}:{line} | {k} | {n} |")


if __name__ == "__main__":
    main()
