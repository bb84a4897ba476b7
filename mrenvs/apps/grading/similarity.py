"""How close a submission's source is to the shipped expert's: a plagiarism flag.

Both sources are normalised before they are compared, so that layout, comments,
docstrings and a consistent renaming of variables change nothing:

1. parsed and printed back (:func:`ast.unparse`) without docstrings: comments, blank
   lines, quotes and spacing are gone;
2. the lines the task's starter file also has are dropped from both (the handed-out
   scaffold is everybody's: only the law a student writes is compared);
3. tokenised line by line, every identifier replaced by its order of first appearance
   in its line (``v = v0 + k * e`` and ``speed = base + gain * err`` are the same line),
   so a consistent renaming, or lines added or removed elsewhere, change nothing.

Step 2 compares these normalised lines, so a renamed copy of a starter line is dropped too.

The score is the larger of difflib's ratio of the two token sequences (``2 M / (|a| + |b|)``,
``M`` matched tokens) and the fraction of the expert's tokens matched (a submission
that contains the expert and more). It is 1.0 for a verbatim or renamed copy, and
:data:`THRESHOLD` separates copies from independent solutions of the same starter
(measured on target_enclosing: the pasted expert scores 1.0, renamed 1.0, without its
imports 0.99; the starter itself 0.0; a full-marks solution written from the starter
0.35). A flag is for the instructor to read the two files side by side, not a verdict.
"""

from __future__ import annotations

import ast
import difflib
import io
import keyword
import tokenize
from dataclasses import dataclass
from pathlib import Path

#: scores at or above this are flagged as near-verbatim copies of the expert
THRESHOLD = 0.8


@dataclass(frozen=True)
class Similarity:
    """The score of a submission against one expert source file."""

    score: float
    reference: str
    threshold: float = THRESHOLD

    @property
    def flagged(self) -> bool:
        return self.score >= self.threshold

    def message(self) -> str:
        verdict = "FLAGGED: near-verbatim copy of" if self.flagged else "similarity to"
        return (f"{verdict} the shipped expert ({self.reference}): {self.score:.2f} "
                f"(flagged at {self.threshold:.2f})")


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


def normalised_lines(source: str) -> list[str]:
    """The source printed back without comments, docstrings or layout, one statement a line."""
    tree = _strip_docstrings(ast.parse(source))
    return [line.strip() for line in ast.unparse(tree).splitlines() if line.strip()]


def canonical_line(line: str) -> str:
    """The tokens of one line, every identifier replaced by its order of first appearance in it."""
    names: dict[str, str] = {}
    out: list[str] = []
    for tok in _line_tokens(line):
        if tok.type in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
                        tokenize.ENDMARKER, tokenize.COMMENT):
            continue
        if tok.type == tokenize.NAME and not keyword.iskeyword(tok.string):
            out.append(names.setdefault(tok.string, f"${len(names)}"))
        else:
            out.append(tok.string)
    return " ".join(out)


def _line_tokens(line: str) -> list[tokenize.TokenInfo]:
    try:
        return list(tokenize.generate_tokens(io.StringIO(line.strip() + "\n").readline))
    except (tokenize.TokenError, IndentationError):
        return []


def similarity(submission: str, reference: str, starter: str | None = None,
               reference_name: str = "expert") -> Similarity:
    """Score ``submission`` against ``reference`` (sources), ignoring the ``starter``'s lines.

    Raises :class:`SyntaxError` if a source does not parse.
    """
    def lines(source: str) -> list[str]:
        return [canonical_line(x) for x in normalised_lines(source)]

    common = set(lines(starter)) if starter else set()
    sub = [t for x in lines(submission) if x not in common for t in x.split()]
    ref = [t for x in lines(reference) if x not in common for t in x.split()]
    if not sub or not ref:
        return Similarity(0.0, reference_name)
    matcher = difflib.SequenceMatcher(None, sub, ref, autojunk=False)
    matched = sum(block.size for block in matcher.get_matching_blocks())
    score = max(2.0 * matched / (len(sub) + len(ref)), matched / len(ref))
    return Similarity(round(score, 3), reference_name)


def similarity_to_file(submission: str, reference: Path, starter: Path | None = None) -> Similarity:
    """:func:`similarity` against the file ``reference`` (named in the report by its last two parts)."""
    name = "/".join(reference.parts[-2:])
    return similarity(submission, reference.read_text(),
                      starter.read_text() if starter and starter.is_file() else None, name)
