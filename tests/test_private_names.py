"""No private name (``_x``) of one module of the package is used by another module.

``from M import _x`` and ``M._x`` (M a module of the package, imported under any alias) are
flagged; private *modules* (``_host``, ``_jit``, ``_column``) used inside the package are fine.
"""

import ast
from pathlib import Path

import dolfinx_meshfree

ROOT = Path(dolfinx_meshfree.__file__).parent
PKG = ROOT.name


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_module(dotted: str) -> bool:
    p = ROOT.parent.joinpath(*dotted.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def _absolute(node: ast.ImportFrom, here: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = here.split(".") if is_package else here.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def private_uses(source: str, here: str, is_package: bool = False) -> list[str]:
    """Cross-module private uses in the source of module ``here``, as 'line: name'."""
    tree = ast.parse(source)
    aliases: dict[str, str] = {}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            mod = _absolute(node, here, is_package)
            for a in node.names:
                full = f"{mod}.{a.name}"
                private = a.name.startswith("_") and not a.name.startswith("__")
                if private and mod != here and mod.startswith(PKG) and not _is_module(full):
                    out.append(f"{node.lineno}: {full}")
                aliases[a.asname or a.name] = full
        elif isinstance(node, ast.Import):
            for a in node.names:
                top = a.name.split(".")[0]
                aliases[a.asname or top] = a.name if a.asname else top
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and node.attr.startswith("_")):
            continue
        if node.attr.startswith("__"):
            continue
        chain, v = [], node.value
        while isinstance(v, ast.Attribute):
            chain.append(v.attr)
            v = v.value
        if isinstance(v, ast.Name) and v.id in aliases:
            target = ".".join([aliases[v.id], *reversed(chain)])
            full = f"{target}.{node.attr}"
            if target.startswith(PKG) and _is_module(target) and not _is_module(full):
                out.append(f"{node.lineno}: {full}")
    return out


def test_no_private_name_crosses_a_module():
    hits = [
        f"{_module_name(f)}:{h}"
        for f in sorted(ROOT.rglob("*.py"))
        for h in private_uses(f.read_text(), _module_name(f), f.name == "__init__.py")
    ]
    assert hits == []


def test_the_check_flags_planted_uses():
    src = (
        "from dolfinx_meshfree.solvers.newton import _merit\n"
        "from dolfinx_meshfree import _host\n"  # a private module: allowed
        "from dolfinx_meshfree.solvers import newton as nw\n"
        "nw._norms\n"
        "from ._dyn import _own\n"
    )
    assert private_uses(src, "dolfinx_meshfree.solvers.dynamic") == [
        "1: dolfinx_meshfree.solvers.newton._merit",
        "5: dolfinx_meshfree.solvers._dyn._own",
        "4: dolfinx_meshfree.solvers.newton._norms",
    ]
