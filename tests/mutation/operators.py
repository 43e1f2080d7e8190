"""Mutation points of one Python module: small realistic bugs, each a text edit of one source span.

The operators are the classic ones (Offutt's sufficient set, plus statement and element deletion):
an arithmetic, comparison or boolean operator swapped, a unary minus or `not` dropped, a number
changed, an `if` condition replaced by `False` (a removed check), one element removed from a list
or tuple literal of two or more (a dropped constraint), one statement deleted. Each mutant is a
replacement of the exact source span of one node (ast end positions), so the rest of the file,
comments included, is untouched. Docstrings, f-strings, annotations, `raise` messages and calls
that only print or log are left alone: mutating them changes no behaviour worth testing.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

_BINOP_SWAPS = {ast.Add: "-", ast.Sub: "+", ast.Mult: "/", ast.Div: "*", ast.FloorDiv: "/", ast.Pow: "*",
                ast.Mod: "*"}
_COMPARE_SWAPS = {ast.Lt: "<=", ast.LtE: "<", ast.Gt: ">=", ast.GtE: ">", ast.Eq: "!=", ast.NotEq: "==",
                  ast.Is: "is not", ast.IsNot: "is", ast.In: "not in", ast.NotIn: "in"}
_QUIET_CALLS = {"print", "log", "debug", "info", "warning", "warn", "error", "status", "update", "add_row",
                "add_column", "console"}


@dataclass(frozen=True)
class Mutant:
    """One bug: replace source[start:end] by `replacement`; `line` and `description` say where and what."""

    module: str
    line: int
    start: int
    end: int
    original: str
    replacement: str
    operator: str

    column: int = 0  # of the node's start, so two equal edits on one line stay apart

    @property
    def description(self) -> str:
        """`line:column: original -> replacement` with long spans cut."""
        def cut(text: str) -> str:
            text = " ".join(text.split())
            return text if len(text) <= 70 else text[:67] + "..."
        return f"{self.line}:{self.column}: {cut(self.original)} -> {cut(self.replacement) or '(deleted)'}"

    def apply(self, source: str) -> str:
        """The mutated module text."""
        return source[:self.start] + self.replacement + source[self.end:]


def _offsets(source: str) -> list[int]:
    """Character offset of the start of each line (1-based line numbers index it after a leading 0)."""
    starts = [0, 0]
    for line in source.splitlines(keepends=True):
        starts.append(starts[-1] + len(line))
    return starts


def _skipped_lines(tree: ast.AST) -> set[int]:
    """Lines of docstrings, annotations, raise statements and quiet calls (print, logging, console output)."""
    lines: set[int] = set()

    def cover(node: ast.AST) -> None:
        lines.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))

    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Module)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                cover(body[0])
        if isinstance(node, (ast.AnnAssign, ast.arg)) and getattr(node, "annotation", None) is not None:
            cover(node.annotation)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.returns is not None:
            cover(node.returns)
        if isinstance(node, (ast.Raise, ast.JoinedStr)):
            cover(node)
        if isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if name in _QUIET_CALLS:
                cover(node)
    return lines


def mutants_of(module: str, source: str) -> list[Mutant]:
    """Every mutation point of `source`, in source order."""
    tree = ast.parse(source)
    starts = _offsets(source)
    skipped = _skipped_lines(tree)
    out: list[Mutant] = []

    def span(node: ast.AST) -> tuple[int, int]:
        return starts[node.lineno] + node.col_offset, starts[node.end_lineno] + node.end_col_offset

    def add(node: ast.AST, replacement: str, operator: str, where: ast.AST | None = None) -> None:
        target = where or node
        if target.lineno in skipped:
            return
        a, b = span(target)
        out.append(Mutant(module, target.lineno, a, b, source[a:b], replacement, operator, target.col_offset))

    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOP_SWAPS:
            left, right = ast.get_source_segment(source, node.left), ast.get_source_segment(source, node.right)
            if left is not None and right is not None:
                add(node, f"({left}) {_BINOP_SWAPS[type(node.op)]} ({right})", "binary operator")
        elif isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in _COMPARE_SWAPS:
            left = ast.get_source_segment(source, node.left)
            right = ast.get_source_segment(source, node.comparators[0])
            if left is not None and right is not None:
                add(node, f"({left}) {_COMPARE_SWAPS[type(node.ops[0])]} ({right})", "comparison")
        elif isinstance(node, ast.BoolOp) and len(node.values) == 2:
            a, b = (ast.get_source_segment(source, v) for v in node.values)
            if a is not None and b is not None:
                add(node, f"({a}) {'or' if isinstance(node.op, ast.And) else 'and'} ({b})", "boolean operator")
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not)):
            inner = ast.get_source_segment(source, node.operand)
            if inner is not None:
                add(node, f"({inner})", "unary operator dropped")
        elif isinstance(node, ast.Constant) and type(node.value) in (int, float) and not isinstance(node.value, bool):
            value = node.value
            changed = (value + 1 if value in (0, 1) else value * 2) if isinstance(value, int) else \
                (1.0 if value == 0.0 else value * 1.5)
            add(node, repr(changed), "number")
        elif isinstance(node, ast.If):
            add(node, "False", "check removed", where=node.test)
        elif isinstance(node, (ast.List, ast.Tuple)) and len(node.elts) >= 2 and isinstance(node.ctx, ast.Load):
            for k, element in enumerate(node.elts):
                kept = [ast.get_source_segment(source, e) for j, e in enumerate(node.elts) if j != k]
                if element.lineno not in skipped and all(kept):
                    a, b = span(node)
                    body = ", ".join(kept) + ("," if isinstance(node, ast.Tuple) and len(kept) == 1 else "")
                    text = f"[{body}]" if isinstance(node, ast.List) else f"({body})"
                    out.append(Mutant(module, element.lineno, a, b, source[a:b], text, "element removed",
                                      element.col_offset))
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.For, ast.While, ast.If, ast.With)):
            body = [s for s in node.body if isinstance(s, (ast.Assign, ast.AugAssign, ast.Expr, ast.Return))]
            if len(node.body) >= 2:
                for statement in body:
                    if not (isinstance(statement, ast.Expr) and isinstance(statement.value, ast.Constant)):
                        add(statement, "pass", "statement deleted")
    out.sort(key=lambda m: (m.start, m.end, m.replacement))
    return [m for m in out if _parses(m.apply(source))]  # e.g. a slice taken out of its subscript does not


def _parses(source: str) -> bool:
    """Whether the text is still Python."""
    try:
        ast.parse(source)
    except SyntaxError:
        return False
    return True
