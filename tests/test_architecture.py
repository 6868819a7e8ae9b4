"""The import rules of docs/architecture.md, checked on the source (every import, lazy ones too)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "collector_model"

#: Layers, lowest first. A module may import its own layer's modules and any lower layer; layers listed
#: together are siblings and do not import each other. "foundation" is every module at the top of the package
#: (errors.py, export.py, ...), which imports no subpackage.
LAYERS = [
    {"foundation"},
    {"model"},
    {"inputs"},
    {"identify"},
    {"fieldlogs", "studies"},
    {"plots", "workbench"},
    {"projects", "report"},
    {"cli"},
]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
#: Third-party packages of the dashboard extra: only these layers import them (export.py lazily, inside functions).
DASHBOARD_ONLY = {"plotly": {"plots", "foundation"}, "kaleido": {"foundation"}}


def _layer(path):
    parts = path.relative_to(PACKAGE).parts
    if parts == ("__main__.py",):
        return "cli"  # python -m collector_model is the command line's entry
    return "foundation" if len(parts) == 1 else parts[0]


def _imports(path):
    """(module imported, line, at module level) for every import statement of a file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top = {id(node) for node in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names if node.module == "collector_model"]
        else:
            continue
        for name in names:
            yield name, node.lineno, id(node) in top


def _target_layer(module):
    parts = module.split(".")
    if parts[0] != "collector_model" or len(parts) == 1:
        return None
    return parts[1] if (PACKAGE / parts[1]).is_dir() else "foundation"


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_subpackage_has_a_layer():
    subpackages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    assert subpackages <= set(RANK), (
        f"collector_model/{sorted(subpackages - set(RANK))} is in no layer: place it in LAYERS here and in the "
        "table of docs/architecture.md")


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_go_only_downwards(path):
    own = _layer(path)
    for module, line, _ in _imports(path):
        target = _target_layer(module)
        if target is None or target == own or RANK[target] < RANK[own]:
            continue
        where = "a sibling" if RANK[target] == RANK[own] else "a higher"
        pytest.fail(f"{path.relative_to(ROOT)}:{line} imports {module}, {where} layer than {own}; "
                    "move the shared code down (see docs/architecture.md)")


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_core_needs_no_dashboard_packages(path):
    own = _layer(path)
    for module, line, module_level in _imports(path):
        root = module.split(".")[0]
        assert root != "streamlit", f"{path.relative_to(ROOT)}:{line}: collector_model never imports streamlit"
        if root in DASHBOARD_ONLY:
            allowed = own in DASHBOARD_ONLY[root] and (own != "foundation" or not module_level)
            assert allowed, (f"{path.relative_to(ROOT)}:{line} imports {root}, which only the dashboard extra installs; "
                             "figures belong in collector_model/plots/")


@pytest.mark.parametrize("path", [ROOT / "app.py", *sorted((ROOT / "pages").glob("*.py"))], ids=lambda p: p.name)
def test_pages_build_no_figures(path):
    for module, line, _ in _imports(path):
        assert module.split(".")[0] not in DASHBOARD_ONLY, f"{path.name}:{line}: figures are built in collector_model/plots/"


def test_nothing_in_the_package_imports_the_pages():
    for path in SOURCES:
        bad = [line for module, line, _ in _imports(path) if module.split(".")[0] in ("pages", "app")]
        assert not bad, f"{path.relative_to(ROOT)}:{bad[0]} imports the Streamlit pages"


def _module_name(path):
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


#: Every module of the package and the pages, by dotted name.
MODULES = {_module_name(p): p for p in [*SOURCES, ROOT / "app.py", *sorted((ROOT / "pages").glob("*.py"))]}


def _resolved_imports(path):
    """Dotted names of the project's modules a file imports, relative and lazy imports included.

    ``from package import name`` counts as importing the module ``package.name`` where that is a module, and
    the package itself otherwise. Importing a submodule is not counted as importing its parent packages:
    Python runs a package's ``__init__`` first, but a partly initialised parent is not a cycle of the code.
    """
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            candidates = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            candidates = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base for alias in node.names]
        else:
            continue
        yield from (c for c in candidates if c in MODULES and c != name)


def import_graph():
    """``{module: set of the project's modules it imports}`` over the package, app.py and the pages."""
    return {name: set(_resolved_imports(path)) for name, path in MODULES.items()}


def find_cycle(graph):
    """One import cycle of ``graph`` as a list of module names (first repeated last), or None."""
    import graphlib

    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as error:
        return list(reversed(error.args[1]))
    return None


def test_no_import_cycles():
    cycle = find_cycle(import_graph())
    assert cycle is None, ("import cycle: " + " -> ".join(cycle)
                           + "; move what both need into a module that imports neither")


def test_cycle_finder_sees_an_added_cycle():
    graph = import_graph()
    graph["collector_model.model.engine"].add("collector_model.cli.main")  # cli.main reaches model.engine
    cycle = find_cycle(graph)
    assert cycle is not None and "collector_model.model.engine" in cycle and "collector_model.cli.main" in cycle


def test_relative_and_lazy_imports_are_edges(tmp_path):
    # a module of the package written with a relative import inside a function: resolved like an absolute one
    package = ROOT / "collector_model" / "model"
    source = package / "_cycle_probe.py"
    try:
        source.write_text("def f():\n    from .engine import fuel_rate\n    from ..cli import main\n", encoding="utf-8")
        MODULES["collector_model.model._cycle_probe"] = source
        assert set(_resolved_imports(source)) == {"collector_model.model.engine", "collector_model.cli.main"}
    finally:
        MODULES.pop("collector_model.model._cycle_probe", None)
        source.unlink(missing_ok=True)
