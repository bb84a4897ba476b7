"""The task layer stays small enough to read: module and function sizes, and named state.

Sizes count code lines only (docstrings, comments and blank lines do not count), as the
task-layer redesign set them: no module under ``mrenvs/tasks/`` above 450 code lines,
no function there above 80.
"""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

import pytest

TASKS_DIR = Path(__file__).resolve().parents[1] / "mrenvs" / "tasks"
MODULES = sorted(TASKS_DIR.rglob("*.py"))
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 80


def code_lines(source: str) -> set[int]:
    """Line numbers that hold code: no docstring, comment or blank line."""
    tree = ast.parse(source)
    docstrings: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0] if node.body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
                    and isinstance(first.value.value, str):
                docstrings.update(range(first.lineno, first.end_lineno + 1))
    skip = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
            tokenize.ENDMARKER}
    lines: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in skip:
            lines.update(n for n in range(tok.start[0], tok.end[0] + 1) if n not in docstrings)
    return lines


def test_the_counter_skips_docstrings_comments_and_blanks():
    src = ('"""Doc\n\nmore."""\n\n# comment\nx = 1  # trailing\n\n'
           'def f():\n    """Doc."""\n    return (x +\n            1)\n')
    assert sorted(code_lines(src)) == [6, 8, 10, 11]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(TASKS_DIR)))
def test_task_modules_and_their_functions_are_small(path: Path):
    source = path.read_text()
    lines = code_lines(source)
    assert len(lines) <= MAX_MODULE_LINES, f"{path.name}: {len(lines)} code lines"
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = sum(node.lineno <= ln <= node.end_lineno for ln in lines)
            assert n <= MAX_FUNCTION_LINES, f"{path.name}: {node.name} has {n} code lines"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(TASKS_DIR)))
def test_task_modules_never_import_the_experts_or_agents(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            assert node.module.split(".")[0] not in ("baselines", "agents"), f"{path.name}: {node.module}"
        if isinstance(node, ast.Import):
            for alias in node.names:
                assert alias.name.split(".")[0] not in ("baselines", "agents"), f"{path.name}: {alias.name}"


def test_every_task_publishes_its_observation_layout():
    import mrenvs

    for name in mrenvs.TASKS:
        for cfg in mrenvs.task_entry(name).test_configs:
            env = mrenvs.parallel_env(name, **cfg)
            layout = env.public.obs_layout
            assert layout is not None, f"{name}: no obs_layout"
            assert layout.width == env.observation_space(env.possible_agents[0]).shape[0], name
