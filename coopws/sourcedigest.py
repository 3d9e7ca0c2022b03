"""Digests of coopws's own code: what a cache or dataset was made by, so that other code gets another key.

The syntax trees are hashed without docstrings: editing prose keeps every key, editing code changes it.
Parsing costs a quarter of a second for the package, so each module's digest is kept in the cache under
the hash of its bytes (with the Python version and this scheme): content-addressed, it is never stale.
"""
from __future__ import annotations

import ast
import hashlib
import sys
from functools import cache
from pathlib import Path

from .files import atomic_write, cache_dir

PACKAGE = Path(__file__).parent
_MEMO_SCHEME = f"ast-dump-without-docstrings 1; python {sys.version_info[0]}.{sys.version_info[1]}\0".encode()


def _syntax_digest(source: str) -> str:
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            node.body = body[1:] or [ast.Pass()]
    return hashlib.sha256(ast.dump(tree).encode()).hexdigest()


def _module_digest(path: Path) -> str:
    raw = path.read_bytes()
    # keyed by what the digest depends on: the bytes, this scheme and the Python whose ast.dump it is
    memo = cache_dir() / "digests" / hashlib.sha256(_MEMO_SCHEME + raw).hexdigest()
    try:
        return memo.read_text()
    except OSError:
        pass
    digest = _syntax_digest(raw.decode("utf-8"))
    try:
        memo.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(memo, lambda tmp: tmp.write_text(digest))
    except OSError:  # a read-only cache: the digest is the same, only slower next time
        pass
    return digest


@cache
def source_digest(modules: tuple[str, ...], package: Path = PACKAGE) -> str:
    """A digest of the named modules of ``package`` (e.g. ``("codegen",)``), docstrings aside."""
    h = hashlib.sha256()
    for name in modules:
        h.update(name.encode() + b"\0" + _module_digest(package / f"{name}.py").encode())
    return h.hexdigest()[:16]
