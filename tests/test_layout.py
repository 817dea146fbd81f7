"""The house rules of docs/architecture.md, read from the import graph of src/jamcert.

No import cycle between modules, no import from a lower layer to a higher one, and no
module importing another module's underscore names (a package's private submodule may be
used inside its own package).
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "jamcert"

#: Layers from the bottom; a module may import its own layer or lower ones.
LAYERS = [
    {"errors", "tolerances"},
    {"packing"},
    {"io", "geometry"},
    {"rigidity"},
    {"opt", "verify"},
    {"pipeline", "snap"},
    {"md"},
    {"scenes", "plot", "export", "cli", "warmup", "batch"},
]


def _layer(mod):
    top = mod.split(".")[1] if "." in mod else ""
    for k, names in enumerate(LAYERS):
        if top in names:
            return k
    return None  # the package's own __init__


def _modules():
    out = {}
    for p in SRC.rglob("*.py"):
        parts = list(p.relative_to(SRC.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        out[".".join(parts)] = (p, is_pkg)
    return out


def _imports(mods):
    """(module, imported module, imported name) for every jamcert import."""
    edges = []
    for mod, (path, is_pkg) in mods.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if not target.startswith("jamcert"):
                    continue
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    edges.append((mod, sub if sub in mods else target, alias.name))
            elif isinstance(node, ast.Import):
                edges += [(mod, a.name, None) for a in node.names if a.name.startswith("jamcert")]
    return edges


MODS = _modules()
EDGES = _imports(MODS)


def test_the_graph_is_read():
    assert len(MODS) > 30 and len(EDGES) > 50
    assert ("jamcert.pipeline.certify", "jamcert.rigidity.assembly", "assemble") in EDGES


def test_no_import_cycle():
    def related(a, b):  # a package's __init__ re-exporting its own submodules is no cycle
        return b.startswith(a + ".") and MODS[a][1]

    graph = {m: {t for s, t, _ in EDGES if s == m and t in MODS and t != m and not related(m, t)}
             for m in MODS}
    state = {}

    def visit(m, path):
        state[m] = "open"
        for t in graph[m]:
            if state.get(t) == "open":
                pytest.fail("import cycle: " + " -> ".join(path[path.index(t):] + [t]))
            if t not in state:
                visit(t, path + [t])
        state[m] = "done"

    for m in graph:
        if m not in state:
            visit(m, [m])


def test_no_submodule_imports_its_own_package_init():
    """A package's __init__ imports its submodules; a submodule importing the __init__ back
    is a cycle (snap/sqp.py once took Newton's internals from snap/__init__)."""
    bad = [f"{s} imports {t}" for s, t, _ in EDGES
           if t in MODS and MODS[t][1] and s.startswith(t + ".")]
    assert not bad, "\n".join(bad)


def test_no_import_from_a_higher_layer():
    bad = []
    for src, dst, _ in EDGES:
        ls, ld = _layer(src), _layer(dst)
        if ls is not None and ld is not None and ld > ls:
            bad.append(f"{src} imports {dst}")
    assert not bad, "\n".join(bad)


def test_no_cross_module_private_import():
    bad = []
    for src, dst, name in EDGES:
        if name is None or not name.startswith("_") or name.startswith("__"):
            continue
        private_submodule = f"{dst}" in MODS and dst.rsplit(".", 1)[0] == src.rsplit(".", 1)[0]
        if dst.endswith("." + name) and private_submodule:
            continue
        bad.append(f"{src} imports {name} from {dst}")
    assert not bad, "\n".join(bad)


def test_tolerances_and_errors_import_nothing_from_jamcert():
    for leaf in ("jamcert.tolerances", "jamcert.errors"):
        assert not [e for e in EDGES if e[0] == leaf]
