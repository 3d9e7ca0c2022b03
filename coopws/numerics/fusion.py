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
    """Source lines with each assignment's and return's arithmetic fused (``_Fuse``); lines without
    a product, and a loop's or a branch's head, as they are; any other line with a product is
    refused (ValueError)."""
    out = []
    for line in lines:
        body = line.lstrip()
        if "*" not in body and "scaled(" not in body:  # no product: nothing to parse
            out.append(line)
            continue
        try:
            statements = ast.parse(body).body
        except SyntaxError:  # the head of a block
            out.append(line)
            continue
        if len(statements) != 1 or not isinstance(statements[0], (ast.Assign, ast.Return)):
            # a product left to the compiler would make the scalar and lane steps differ
            raise ValueError(f"a generated line fused can only be one assignment or return: {line}")
        out.append(line[: len(line) - len(body)] + ast.unparse(_Fuse().visit(statements[0])))
    return out
