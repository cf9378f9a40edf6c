"""The largest modules and functions of ``src/larkit`` in lines, as a table (issue 13's closing note).

Usage: ``python benchmarks/code_size.py [SRC_DIR] [N]`` (default ``src/larkit``, 10 rows).
A function's size is ``end_lineno - lineno + 1`` of its ``def`` (decorators excluded,
nested functions counted inside their parent and also on their own).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path


def sizes(src: Path) -> tuple[list[tuple[int, str]], list[tuple[int, str]]]:
    modules: list[tuple[int, str]] = []
    functions: list[tuple[int, str]] = []
    for path in sorted(src.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        rel = path.relative_to(src.parent).as_posix()
        modules.append((len(text.splitlines()), rel))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                assert node.end_lineno is not None
                functions.append((node.end_lineno - node.lineno + 1, f"{rel}:{node.name}"))
    return sorted(modules, reverse=True), sorted(functions, reverse=True)


def main() -> None:
    src = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("src/larkit")
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    modules, functions = sizes(src)
    print(f"{'lines':>6}  module ({len(modules)} modules, {sum(m for m, _ in modules)} lines)")
    for lines, name in modules[:n]:
        print(f"{lines:>6}  {name}")
    print(f"\n{'lines':>6}  function ({len(functions)} functions)")
    for lines, name in functions[:n]:
        print(f"{lines:>6}  {name}")


if __name__ == "__main__":
    main()
