"""The generated kernels' arithmetic as explicit fused multiply-adds: ``fused`` rewrites each
statement's products as ``kernel_runtime.fmul`` and each sum or difference of a product and another
term as one ``kernel_runtime.fma``, the same operations in the scalar and the lane steps (the
compiler's own contraction fuses packed and scalar code differently)."""

from __future__ import annotations

import ast


class _Fuse(ast.NodeTransformer):
    """An expression's products as ``fmul`` and each sum or difference of a product (``fmul``, or a
    real constant's ``scaled``) and another term as one ``fma``: 13 % off a pose step's velocity
    and 20 % off its chord (BENCHMARKS.md, session 23). Negations are exact, so a - b c is
    fma(-b, c, a). Subscripts (the lanes' offsets) are integers and stay as they are."""

    def visit_Subscript(self, node):
        return node

    def visit_BinOp(self, node):
        self.generic_visit(node)
        if isinstance(node.op, ast.Mult):
            return _call("fmul", node.left, node.right)
        if not isinstance(node.op, (ast.Add, ast.Sub)):
            return node
        for product, other in ((node.right, node.left), (node.left, node.right)):
            name = getattr(product.func, "id", "") if isinstance(product, ast.Call) else ""
            if name in ("fmul", "scaled"):
                a, b = product.args if name == "fmul" else product.args[::-1]
                if isinstance(node.op, ast.Sub):
                    if product is node.left:
                        other = ast.UnaryOp(ast.USub(), other)
                    else:
                        a = ast.UnaryOp(ast.USub(), a)
                return _call("fma", a, b, other)
        return node


def _call(name, *args):
    return ast.Call(ast.Name(name, ast.Load()), list(args), [])


def fused(lines: list[str]) -> list[str]:
    """Source lines with each assignment's and return's arithmetic fused (``_Fuse``); the other
    lines (a loop's or a branch's head) as they are."""
    out = []
    for line in lines:
        body = line.lstrip()
        if "*" not in body and "scaled(" not in body:  # no product: nothing to parse
            out.append(line)
            continue
        try:
            statement = ast.parse(body).body[0]
        except SyntaxError:  # the head of a block
            out.append(line)
            continue
        if isinstance(statement, (ast.Assign, ast.Return)):
            line = line[: len(line) - len(body)] + ast.unparse(_Fuse().visit(statement))
        out.append(line)
    return out
