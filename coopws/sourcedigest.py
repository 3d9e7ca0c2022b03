"""Digests of coopws's own code: what a cache or dataset was made by, so that other code gets another key.

The syntax trees are hashed without docstrings: editing prose keeps every key, editing code changes it.
"""
from __future__ import annotations

import ast
import hashlib
from functools import cache
from pathlib import Path

PACKAGE = Path(__file__).parent


@cache
def source_digest(modules: tuple[str, ...], package: Path = PACKAGE) -> str:
    """A digest of the named modules of ``package`` (e.g. ``("codegen",)``), docstrings aside."""
    h = hashlib.sha256()
    for name in modules:
        tree = ast.parse((package / f"{name}.py").read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                    and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
        h.update(name.encode() + b"\0" + ast.dump(tree).encode())
    return h.hexdigest()[:16]
