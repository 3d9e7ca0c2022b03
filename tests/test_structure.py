"""The package's shape, checked from its source (README, "Where things are"): no import cycle,
the layers import downwards only, and modules and functions stay small or say why not.

The imports are read from the syntax trees (every import, function-level ones included, relative
ones resolved), independently of ``coopws.sourcedigest``, which this checks rather than trusts.
"""

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "coopws"

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
SIZE_REASON = re.compile(r"^\s*#\s*size:\s*\S")

# the stages below the presentation layer, and what none of them may import
LOWER = ("model", "numerics", "counts", "study")
UPPER = ("report", "viewer", "cli", "api")


def _modules() -> dict[str, Path]:
    """Every module of the package by dotted name (``coopws.numerics.solve``; a package by its
    own name)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ("coopws",) + path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _is_type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _targets(name: str, path: Path, node: ast.AST) -> list[str]:
    """The coopws modules one import statement of module ``name`` loads."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "coopws"]
    if node.level:
        # the package the module is in (a package's __init__ is in the package itself)
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        base = package[: len(package) - node.level + 1]
        source = ".".join(base + (node.module.split(".") if node.module else []))
    else:
        source = node.module or ""
    if source.split(".")[0] != "coopws":
        return []
    out = []
    for alias in node.names:
        sub = f"{source}.{alias.name}"
        out.append(sub if sub in MODULES else source)  # a submodule, or a name defined in source
    return out


def _imports(type_checking: bool) -> dict[str, set[str]]:
    """module -> the coopws modules it imports anywhere in its body (``if TYPE_CHECKING:`` blocks
    included only when ``type_checking``: they never run, so they make no cycle)."""
    graph = {}
    for name, path in MODULES.items():
        found: set[str] = set()

        def visit(node, name=name, path=path, found=found):
            if _is_type_checking(node) and not type_checking:
                return
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                found.update(t for t in _targets(name, path, node) if t != name)
            for child in ast.iter_child_nodes(node):
                visit(child)

        visit(ast.parse(path.read_text(encoding="utf-8")))
        unknown = {t for t in found if t not in MODULES}
        assert not unknown, f"{name} imports {sorted(unknown)}, which the scan cannot find"
        graph[name] = found
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def strong(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def test_the_scan_sees_relative_and_function_level_imports():
    """The scan itself: a cycle through a function-level relative import is found."""
    graph = _imports(type_checking=False)
    assert "coopws.numerics.solve" in graph["coopws.api"]  # from .numerics.solve import ...
    assert "coopws.viewer.app" in graph["coopws.cli.view_verb"]  # inside a function
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle():
    cycles = _cycles(_imports(type_checking=False))
    assert not cycles, "import cycles in coopws/: " + "; ".join(" <-> ".join(c) for c in cycles)


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_layers_import_downwards_only():
    """Data flows model -> numerics -> counts -> study -> report / viewer; cli and api on top."""
    rules = {layer: UPPER for layer in LOWER}
    rules["report"] = ("viewer", "cli")
    rules["viewer"] = ("report", "cli")
    bad = [
        f"{module} imports {target}"
        for module, targets in sorted(_imports(type_checking=True).items())
        for target in sorted(targets)
        if _layer(target) in rules.get(_layer(module), ())
    ]
    assert not bad, "imports against the layering:\n" + "\n".join(bad)


def _oversize(files: list[Path], root: Path) -> list[str]:
    """Modules over MAX_MODULE_LINES and functions over MAX_FUNCTION_LINES without a
    ``# size: <reason>`` line (in a module's first 15 lines; on the line above a function)."""
    out = []
    for path in files:
        lines = path.read_text(encoding="utf-8").splitlines()
        if len(lines) > MAX_MODULE_LINES and not any(SIZE_REASON.match(x) for x in lines[:15]):
            out.append(f"{path.relative_to(root)}: {len(lines)} lines")
        for node in ast.walk(ast.parse("\n".join(lines))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            length = node.end_lineno - node.lineno + 1
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            above = lines[first - 2] if first >= 2 else ""
            if length > MAX_FUNCTION_LINES and not SIZE_REASON.match(above):
                where = f"{path.relative_to(root)}:{node.lineno}"
                out.append(f"{where} {node.name}(): {length} lines")
    return out


def test_the_size_rule_sees_a_reason(tmp_path):
    """The rule itself: a long function is named, and passes with a reason above it."""
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (tmp_path / "long.py").write_text(f"def long():\n{body}\n")
    (tmp_path / "excused.py").write_text(
        f"# size: generated, one line per term\ndef long():\n{body}\n"
    )
    files = [tmp_path / "long.py", tmp_path / "excused.py"]
    assert _oversize(files, tmp_path) == [f"long.py:1 long(): {MAX_FUNCTION_LINES + 1} lines"]


def _assert_small(paths: list[Path]) -> None:
    offenders = _oversize(paths, PACKAGE.parent)
    assert not offenders, "over the size limits, with no '# size: <reason>' line:\n" + "\n".join(
        offenders
    )


NUMERICS = PACKAGE / "numerics"


def test_modules_and_functions_are_small_or_say_why():
    _assert_small([p for p in MODULES.values() if NUMERICS not in p.parents])


def test_numerics_modules_and_functions_are_small_or_say_why():
    _assert_small([p for p in MODULES.values() if NUMERICS in p.parents])
