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
    {"plots", "dashboard"},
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
