"""Lines of scenario code, a measure of the library's fitness (issue 13; docs/patrol.md).

A line counts when Python's tokenizer finds code on it: blank lines, comments and docstrings
(the string that opens a module, class or function) do not count; a statement over several lines
counts each of them. Prints one row per file and per scenario (code lines, all lines), then, as
its very last line, one JSON object of the totals.

    python benchmarks/scenario_lines.py
"""

from __future__ import annotations

import ast
import io
import json
import sys
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: scenario -> its files, relative to the repository root
SCENARIOS = {
    "stl_cbf/patrol": sorted((ROOT / "stl_cbf/patrol").glob("*.py")),
    "patrol.py": [ROOT / "patrol.py"],
    "experiments/patrol_campaign.py": [ROOT / "experiments/patrol_campaign.py"],
    "stl_cbf/maze": sorted((ROOT / "stl_cbf/maze").glob("*.py")),
    "main.py": [ROOT / "main.py"],
}
SKIPPED = {
    tokenize.COMMENT,
    tokenize.NL,
    tokenize.NEWLINE,
    tokenize.INDENT,
    tokenize.DEDENT,
    tokenize.ENCODING,
    tokenize.ENDMARKER,
}


def _docstring_lines(tree: ast.AST) -> set[int]:
    """Line numbers of the docstrings of the module and of every class and function."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0] if node.body else None
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                lines.update(range(first.lineno, first.end_lineno + 1))
    return lines


def count_lines(source: str) -> int:
    """Lines of ``source`` with code on them (module docstring)."""
    docstrings = _docstring_lines(ast.parse(source))
    code: set[int] = set()
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type in SKIPPED:
            continue
        if token.type == tokenize.STRING and token.start[0] in docstrings:
            continue
        code.update(range(token.start[0], token.end[0] + 1))
    return len(code)


def main() -> int:
    """Print the table and the JSON line."""
    totals = {}
    print(f"{'file':<44} {'code':>6} {'all':>6}")
    for scenario, files in SCENARIOS.items():
        code = lines = 0
        for path in files:
            source = path.read_text(encoding="utf-8")
            n_code, n_all = count_lines(source), len(source.splitlines())
            code, lines = code + n_code, lines + n_all
            if len(files) > 1:
                print(f"  {path.relative_to(ROOT)!s:<42} {n_code:>6} {n_all:>6}")
        print(f"{scenario:<44} {code:>6} {lines:>6}")
        totals[scenario] = {"code": code, "all": lines}
    print(json.dumps(totals, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
