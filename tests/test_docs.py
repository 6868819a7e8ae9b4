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


#: Name endings that carry a unit; a parameter named so states the unit in brackets in its description.
UNIT_SUFFIX = re.compile(r"_(rpm|kw|kwh|bar|nm|mm|m|s|hz|pct|l|kg|m_per_s|l_per_min|kg_per_h|kg_per_l|kg_per_kwh"
                         r"|cc_per_rev|ha_per_h|l_per_ha|mj_per_kg|m_per_s2|[a-z_]*per_[a-z0-9_]+)$")


def _parameter_sections(path):
    """(function name, its arguments, {documented argument: description}) of every public module function."""
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if not isinstance(node, ast.FunctionDef) or node.name.startswith("_"):
            continue
        args = [a.arg for a in (*node.args.posonlyargs, *node.args.args, *node.args.kwonlyargs)]
        if node.args.vararg:
            args.append("*" + node.args.vararg.arg)
        if node.args.kwarg:
            args.append("**" + node.args.kwarg.arg)
        doc = ast.get_docstring(node) or ""
        section = doc.split("\nParameters\n----------\n", 1)[1] if "\nParameters\n----------\n" in doc else ""
        section = re.split(r"\n\n(?=[A-Z][a-z]+\n-+\n)", section, maxsplit=1)[0]
        described, current = {}, None
        for line in section.splitlines():
            if line and not line.startswith(" "):
                names = line.split(" : ")[0]
                current = [n.strip() for n in names.split(",")]
                for n in current:
                    described[n] = ""
            elif current:
                for n in current:
                    described[n] += line.strip() + " "
        yield node.name, args, described


@pytest.mark.parametrize("path", sorted([*ROOT.glob("collector_model/model/*.py"), *ROOT.glob("collector_model/identify/*.py")]),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_public_functions_document_every_parameter_with_its_unit(path):
    for name, args, described in _parameter_sections(path):
        missing = [a for a in args if a not in described]
        assert not missing, f"{path.name}: {name} has no numpydoc Parameters entry for {', '.join(missing)}"
        unitless = [a for a in args if UNIT_SUFFIX.search(a) and "[" not in described[a]]
        assert not unitless, f"{path.name}: {name}: give the unit in brackets for {', '.join(unitless)}"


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
