"""The rule for text from users, checked on the pages' source: every text a page hands to Streamlit is escaped.

Streamlit renders labels, help texts, messages, captions, headers, expander labels, tab labels and progress
texts as Markdown (with KaTeX between ``$``). So each such argument in ``app.py`` and ``pages/*.py`` must be a
literal, text passed through ``safe`` (:func:`collector_model.safe_text.markdown_text`), a number (an
f-string field with a format, ``len(...)``), a constant of a module (an UPPERCASE name or a module's attribute,
no call), or an expression reviewed here as the program's own text (``REVIEWED``). A helper of the pages
(``S.flash``, ``S.table``, ...) is checked where it is called, and its text parameter where it is used is
trusted. A new label built from a scenario, project, file or column name fails this test until escaped.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [ROOT / "app.py", *sorted((ROOT / "pages").glob("*.py"))]

#: Streamlit calls whose text is Markdown: call name -> (positional indexes, keywords) that are text.
WIDGET = ((0,), ("label", "help"))
STREAMLIT_TEXT = {
    **{name: ((0,), ("body",)) for name in ("success", "info", "warning", "error", "toast", "caption", "markdown",
                                            "header", "subheader", "title")},
    "write": ((0, 1, 2, 3), ()),
    "expander": ((0,), ("label",)), "popover": ((0,), ("label", "help")), "status": ((0,), ("label",)),
    "tabs": ((0,), ("tabs",)), "spinner": ((0,), ("text",)), "progress": ((1,), ("text",)),
    "metric": ((0,), ("label", "help", "delta")),
    **{name: WIDGET for name in ("button", "download_button", "form_submit_button", "link_button", "page_link",
                                 "checkbox", "toggle", "selectbox", "multiselect", "slider", "select_slider",
                                 "number_input", "text_input", "text_area", "file_uploader", "date_input",
                                 "time_input", "color_picker", "data_editor", "chat_input")},
    # options of these are Markdown too (format_func is checked to be a constant mapping's .get)
    **{name: ((0,), ("label", "help", "captions", "format_func")) for name in ("radio", "pills", "segmented_control")},
    **{name: ((), ("help",)) for name in ("NumberColumn", "TextColumn", "CheckboxColumn", "SelectboxColumn")},
}
#: Helpers of the pages that hand text on to Streamlit: name -> (positional indexes, keywords).
HELPER_TEXT = {
    "flash": ((0,), ("message",)), "apply_action": ((1, 2, 3), ("working", "success", "unchanged")),
    "csv_button": ((3,), ("label",)), "table": ((3,), ("label",)), "page_header": ((0, 1), ("title", "intro")),
    "monte_carlo_form": ((2,), ("submit_label",)), "range_form": ((5,), ("speed_word", "travel_help")),
    "changed": ((1,), ("message",)),
}
#: Calls whose result is safe to show: the escaping itself, and numbers.
SAFE_CALLS = {"safe", "markdown_text", "len", "int", "float", "round", "abs", "min", "max", "sum"}

#: Expressions of the program's own text (never from a file, a name or a header a user gave), by file.
REVIEWED = {
    "_shared.py": {
        "wb.willans_source": "one of the calibration's choices (validated on restore)",
        "wb.hydraulic_engine_power": "one of the calibration's choices (validated on restore)",
        "reporting.calibration_digest(wb.calibration)": "hexadecimal digest",
        "problem": "the PNG export's own install hint",
        "dtype.title": "a dataset type's title",
        "w['column']": "the canonical column a unit cross-check names (shown as code)",
        "label": "a scenario field's label from its metadata",
    },
    "_projects.py": {"opened.version": "a version number", "saved.version": "a version number",
                     "exc.newer.info.version": "a version number"},
    "_studies.py": {
        "prefix": "the Monte Carlo run's own progress text, with numbers",
        "message": "the Monte Carlo run's own progress text",
        "limits.speed_reason": "the slider bounds' own explanation",
        "limits.search_reason": "the slider bounds' own explanation",
        "label": "the map's ranges in use: numbers and units",
    },
    "calibration.py": {"wb.willans_source": "see _shared.py", "wb.hydraulic_engine_power": "see _shared.py",
                       "source": "a choice of the Willans source radio", "hyd": "a choice of the radio beside it",
                       "pdf_problem": "the PDF export's own install hint"},
    "data.py": {
        "dtype.title": "a dataset type's title",
        "col.name": "a column of the table's specification",
        "col.description": "a column of the table's specification",
        "canonical": "a column of the table's specification",
        "written": "one of the unit labels offered (the header's unit, matched to the known ones)",
        "label": "a machine constant's label from its metadata",
        "help_text": "a machine constant's metadata",
        "report.rows_read": "a number", "report.rows_kept": "a number", "preview.raw.shape[1]": "a number",
        "t.title": "a dataset type's title",
        "column": "a canonical column whose unit is settled", "unit": "a unit label of the unit tables",
        "quantity": "the words of a canonical column", "suspect['unit']": "a unit label of the unit tables",
        "suspect['read']": "a unit label of the unit tables",
    },
    "design.py": {
        "key": "a decision variable of the design's choices",
        "result.baseline.failure_text()": "the limits the baseline breaks, with numbers",
        "result.binding_constraints": "names of the design's constraints",
        "DW.example_profile_table()": "data_editor's data (a table, not a label)",
        "DW.saving_delta(result)": "a saving in numbers",
    },
    "duty_cycle.py": {"P.duty_segments(DEFAULT_SEGMENTS)": "data_editor's data (a table, not a label)"},
    "efficiencies.py": {"label": "a calibration parameter's label", "unit": "its unit",
                        "name": "a calibration parameter's name"},
    "logs.py": {
        "channel": "a channel of the log reader", "description": "a channel's description",
        "unit_labels[0]": "a channel's unit", "title": "a settings group's title", "f.label": "a setting's label",
        "f.unit": "a setting's unit", "f.help": "a setting's help", "choices.get": "a setting's choices",
        "line": "the example logs' description", "k": "a result the logs cannot give (the program's key)",
    },
    "scenarios.py": {"label": "a scenario field's label", "help_text": "a scenario field's metadata, with numbers",
                     "drawn[0]": "a map style offered", "drawn[1]": "a resolution offered",
                     "drawn[2]": "the program's own word"},
    "transients.py": {"k": "an event kind of the page's own list", "v": "its description"},
    "validation.py": {"row.quantity": "a validated quantity's name", "name": "a validated quantity's name",
                      "infeasible": "a number"},
    "engine.py": {"w.source": "the Willans line's route (samples or engine-curves, validated on restore)"},
}


def _imported_modules(tree):
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names |= {a.asname or a.name for a in node.names}
    return names


def _literal(node):
    if isinstance(node, ast.IfExp):
        return _literal(node.body) and _literal(node.orelse)
    return isinstance(node, ast.Constant)


def _constant_names(tree):
    """Names only ever assigned literal text (``unchanged = "..."``, ``tag = " (x)" if ... else ""``)."""
    assigned = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    assigned.setdefault(target.id, []).append(_literal(node.value))
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign, ast.For, ast.comprehension, ast.NamedExpr)):
            for target in ast.walk(node.target):
                if isinstance(target, ast.Name):
                    assigned.setdefault(target.id, []).append(False)
    return {name for name, literal in assigned.items() if all(literal)}


def _constant_chain(node, modules):
    """An attribute or subscript chain (no call) rooted at an UPPERCASE name or an imported module."""
    while isinstance(node, (ast.Attribute, ast.Subscript)):
        node = node.value
    return isinstance(node, ast.Name) and (node.id.isupper() or node.id in modules - {"S", "T"})


class _Checker:
    def __init__(self, path):
        self.path, self.tree = path, ast.parse(path.read_text(encoding="utf-8"))
        self.modules = _imported_modules(self.tree)
        self.reviewed = REVIEWED.get(path.name, {})
        self.constants = _constant_names(self.tree)
        self.used = set()
        self.problems = []

    def safe(self, node, trusted):
        if isinstance(node, ast.Constant) or (isinstance(node, ast.Name) and node.id in trusted | self.constants):
            return True
        if isinstance(node, ast.JoinedStr):
            return all(isinstance(v, ast.Constant) or v.format_spec is not None or self.safe(v.value, trusted)
                       for v in node.values)
        if isinstance(node, ast.BinOp):
            return self.safe(node.left, trusted) and self.safe(node.right, trusted)
        if isinstance(node, ast.BoolOp):
            return all(self.safe(v, trusted) for v in node.values)
        if isinstance(node, ast.IfExp):
            return self.safe(node.body, trusted) and self.safe(node.orelse, trusted)
        if isinstance(node, (ast.List, ast.Tuple)):
            return all(self.safe(e.value if isinstance(e, ast.Starred) else e, trusted) for e in node.elts)
        if isinstance(node, (ast.GeneratorExp, ast.ListComp)):
            return self.safe(node.elt, trusted)
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if name in SAFE_CALLS or (isinstance(func, ast.Name) and func.id in trusted):  # a helper's text function
                return True
            if name == "join" and isinstance(func, ast.Attribute) and isinstance(func.value, ast.Constant):
                return all(self.safe(a, trusted) for a in node.args)
            if name in ("get", "upper", "lower", "title", "replace", "removeprefix") and isinstance(func, ast.Attribute):
                # a constant mapping's .get, a changed case, one escaped text put in place of another
                return self.safe(func.value, trusted) and all(self.safe(a, trusted) for a in node.args)
        if _constant_chain(node, self.modules):
            return True
        source = ast.unparse(node)
        if source in self.reviewed:
            self.used.add(source)
            return True
        return False

    def check(self):
        self._visit(self.tree, frozenset())
        return self.problems

    def _visit(self, node, trusted):
        for child in ast.iter_child_nodes(node):
            inner = trusted
            if isinstance(child, (ast.FunctionDef, ast.Lambda)) and getattr(child, "name", None) in HELPER_TEXT:
                params = HELPER_TEXT[child.name]
                names = [a.arg for a in child.args.args]
                inner = trusted | {names[i] for i in params[0] if i < len(names)} | set(params[1])
            if isinstance(child, ast.Call):
                self._check_call(child, trusted)
            self._visit(child, inner)

    def _receiver_ok(self, func):
        """A Streamlit call: on st, a container or column (a local name, an item of a list), not another module."""
        if not isinstance(func, ast.Attribute):
            return False
        root = func.value
        while isinstance(root, (ast.Attribute, ast.Subscript, ast.Call)):
            root = root.func if isinstance(root, ast.Call) else root.value
        return isinstance(root, ast.Name) and (root.id == "st" or root.id not in self.modules)

    def _check_call(self, call, trusted):
        func = call.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        if name in HELPER_TEXT and (not isinstance(func, ast.Attribute) or func.value.id in ("S", "T")
                                    if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name) else True):
            spec = HELPER_TEXT[name]
        elif name in STREAMLIT_TEXT and self._receiver_ok(func):
            spec = STREAMLIT_TEXT[name]
        else:
            return
        positions, keywords = spec
        args = [call.args[i] for i in positions if i < len(call.args) and not isinstance(call.args[i], ast.Starred)]
        args += [k.value for k in call.keywords if k.arg in keywords]
        for arg in args:
            if isinstance(arg, ast.Lambda):
                continue  # apply_action's action
            if not self.safe(arg, trusted):
                self.problems.append(f"{self.path.name}:{arg.lineno}: {name}(...) is given {ast.unparse(arg)[:100]!r}, "
                                     "which may hold user text: pass it through S.safe(...)")


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_text_handed_to_streamlit_is_escaped(path):
    checker = _Checker(path)
    problems = checker.check()
    assert not problems, "\n".join(problems)
    stale = set(checker.reviewed) - checker.used
    assert not stale, f"{path.name}: REVIEWED lists expressions no longer used: {sorted(stale)}"


def test_the_check_finds_a_raw_scenario_name():
    code = ("import streamlit as st\nfrom pages import _shared as S\n"
            "st.button(f\"Remove '{base.name}'\")\nS.flash(f\"'{sc.name}' added\")\n"
            "st.download_button(sc.name, data=b'')\nst.warning(w['message'])\nst.button(S.safe(sc.name))\n"
            "st.caption(f'{n:.3f} kW, {len(rows)} rows: ' + S.safe(name))\n")
    checker = _Checker.__new__(_Checker)
    checker.path, checker.tree = Path("x.py"), ast.parse(code)
    checker.modules, checker.reviewed, checker.used, checker.problems = _imported_modules(checker.tree), {}, set(), []
    checker.constants = _constant_names(checker.tree)
    assert [p.split(":")[1] for p in checker.check()] == ["3", "4", "5", "6"]


#: Pages that call ``st.file_uploader`` themselves: the wrapper only.
OWN_UPLOADERS = {"_shared.py"}


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_uploads_go_through_the_wrapper_that_names_a_file_of_another_type(path):
    calls = [n.lineno for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
             if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "file_uploader"
             and isinstance(n.func.value, ast.Name) and n.func.value.id == "st"]
    assert path.name in OWN_UPLOADERS or not calls, (
        f"{path.name}:{calls[0]} calls st.file_uploader: use S.file_uploader (a file of another type sent past the "
        "browser's filter then gets a message, not an exception box)")
