"""No module outside teleop_live/controllers/ and teleop_live/reproduce/ names a law: a law is
one file, and adding one changes nothing else."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from teleop_live.controllers import ALIASES, SHIPPED

PACKAGE = Path(__file__).resolve().parent.parent / "teleop_live"
ALLOWED = ("controllers", "reproduce")
EXAMPLES = {("wire/commands.py", "p_d")}
"""Strings that name a law as an example only: the command table's example (docs/zenoh.md);
nothing breaks or needs an edit when a law is added."""


def _strings(path: Path) -> list[tuple[int, str]]:
    """The string constants of a module that are not docstrings or comments."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            if isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                docs.add(id(body[0].value))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            out.append((node.lineno, node.value))
    return out


def test_only_the_laws_and_the_reproduction_name_a_law():
    names = {cls.name for cls in SHIPPED} | set(ALIASES)
    alternatives = "|".join(re.escape(n) for n in sorted(names))
    word = re.compile(r"(?<![\w.+])(" + alternatives + r")(?![\w+])")
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] in ALLOWED:
            continue
        for line, text in _strings(path):
            if (str(rel), text) in EXAMPLES:
                continue
            if text in names or (len(text) < 200 and word.fullmatch(text.strip())):
                found.append(f"{rel}:{line}: {text!r}")
    assert not found, "a law named outside controllers/ and reproduce/:\n" + "\n".join(found)
