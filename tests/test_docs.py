"""The model's documentation lives in the repository: docs/model.md, and References on the equations."""

import ast
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CITES_A_SOURCE = re.compile(r"article (Eq|section|Table)|ASABE D497")


def _documented(path):
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and ast.get_docstring(node):
            yield node.name, ast.get_docstring(node)


@pytest.mark.parametrize("path", sorted([*ROOT.glob("collector_model/model/*.py"), *ROOT.glob("collector_model/studies/*.py")]),
                         ids=lambda p: p.name)
def test_functions_citing_the_article_or_a_standard_carry_references(path):
    for name, doc in _documented(path):
        if not CITES_A_SOURCE.search(doc):
            continue
        assert "\nReferences\n----------\n" in doc, f"{path.name}: {name} cites a source; add a numpydoc References section"
        refs = doc.split("\nReferences\n----------\n", 1)[1]
        assert re.search(r"\.\. \[1\] (Min et al\., (?s:.*)Actuators 2026, 15\(1\), 8|ASABE D497\.7)", refs), (path.name, name)


def test_model_notes_are_in_the_repository():
    text = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    for heading in ("## Equations", "## How the article is read", "## What the article does not publish",
                    "## Inconsistencies in the article"):
        assert heading in text
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    outside = re.compile("NOTES" + r"\.md|\.\./" + "shared")  # split so this file does not match itself
    for name in tracked:
        path = ROOT / name
        if path.suffix in {".py", ".md", ".toml", ".txt", ".sh"} and path.is_file():
            assert not outside.search(path.read_text(encoding="utf-8", errors="replace")), f"{name} cites a file outside"
