"""No function of addon/ is longer than 40 lines (its def to its last line, docstring included): a rule
the repository keeps so that each function reads in one screen."""
import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAX_LINES = 40


def long_functions(source: str) -> list[tuple[str, int]]:
    """(name, lines) of each function of ``source`` longer than MAX_LINES."""
    return [(node.name, node.end_lineno - node.lineno + 1) for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_LINES]


def test_the_check_counts_a_long_function():
    body = "\n".join(f"    x{i} = {i}" for i in range(40))
    assert long_functions(f"def f():\n{body}\n") == [("f", 41)]
    assert long_functions("def g():\n    pass\n") == []


def test_no_function_of_the_addon_is_over_40_lines():
    found = {f"{p.relative_to(REPO)}:{name}": n for p in sorted((REPO / "addon").rglob("*.py"))
             for name, n in long_functions(p.read_text())}
    assert found == {}
