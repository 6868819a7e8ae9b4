"""Hostile inputs by class, built in code: impossible calibrations and machines, requests past the budget,
requests refused with exit status 2, and strings that are markup. Each case names what the refusal must say.
"""

from __future__ import annotations

import json

from collector_model.identify.calibration import default_calibration
from collector_model.inputs.spec import DATA_DIR

SPEC = (DATA_DIR / "machine_spec.toml").read_text(encoding="utf-8")
EXAMPLE_LOG = DATA_DIR / "example_log_synthetic_2.csv"


def calibration_text(change):
    """The default calibration's JSON with ``change(doc)`` applied."""
    doc = json.loads(default_calibration().to_json())
    change(doc)
    return json.dumps(doc)


def _set(path, value):
    def change(doc):
        *parents, last = path.split(".")
        for p in parents:
            doc = doc[p]
        doc[last] = value
    return change


#: (name, change of the calibration document, key the refusal names)
IMPOSSIBLE_CALIBRATIONS = [
    ("overridden-integers", _set("overridden", [1, 2]), "overridden"),
    ("overridden-unknown", _set("overridden", ["rated_power_kw"]), "overridden"),
    ("negative-no-load-fuel", _set("willans.no_load.intercept_kg_per_h", -5.0), "willans.no_load"),
    ("eta-h-5", _set("hydraulic_efficiency", 5.0), "hydraulic_efficiency"),
    ("eta-h-negative", _set("hydraulic_efficiency", -0.3), "hydraulic_efficiency"),
    ("hst-factor-50", _set("hst.correction_factor", 50.0), "hst.correction_factor"),
    ("negative-pressure", _set("pump_pressure_bar", -10.0), "pump_pressure_bar"),
    ("zero-pressure", _set("pump_pressure_bar", 0.0), "pump_pressure_bar"),
    ("negative-torque", _set("sprocket_torque_nm", -1.0), "sprocket_torque_nm"),
    ("zero-reference-speed", _set("reference_engine_speed_rpm", 0.0), "reference_engine_speed_rpm"),
    ("tiny-reference-speed", _set("reference_engine_speed_rpm", 1e-9), "reference_engine_speed_rpm"),
    ("willans-slope-5", _set("willans.slope_coeffs_kg_per_kwh", [5.0, 0.0, 0.0]), "willans.slope_coeffs_kg_per_kwh"),
    ("willans-slope-efficiency-above-1", _set("willans.slope_coeffs_kg_per_kwh", [0.05, 0.0, 0.0]),
     "willans.slope_coeffs_kg_per_kwh"),
    ("bsfc-below-heat", _set("full_load.bsfc_g_per_kwh", [10.0] * 11), "full_load.bsfc_g_per_kwh"),
    ("volumetric-efficiency-2", _set("pump_volumetric_efficiency", 2.0), "pump_volumetric_efficiency"),
    ("provenance-number", _set("provenance", {"willans": 3}), "provenance"),
    ("tiny-sprocket", _set("sprocket_pitch_diameter_mm", 1e-6), "sprocket_pitch_diameter_mm"),
    ("negative-sprocket", _set("sprocket_pitch_diameter_mm", -1.0), "sprocket_pitch_diameter_mm"),
]

#: (name, replacement in data/machine_spec.toml, key the refusal names)
IMPOSSIBLE_MACHINES = [
    ("rated-power-1e308", ("rated_power_kw = 25.4", "rated_power_kw = 1e308"), "rated_power_kw"),
    ("rated-power-10-400", ("rated_power_kw = 25.4", "rated_power_kw = 1" + "0" * 400), "rated_power_kw"),
    ("tiny-reference-speed", ("reference_engine_speed_rpm = 2600", "reference_engine_speed_rpm = 1e-9"),
     "reference_engine_speed_rpm"),
    ("tiny-sprocket", ("sprocket_pitch_diameter_mm = 191", "sprocket_pitch_diameter_mm = 1e-6"),
     "sprocket_pitch_diameter_mm"),
    ("idle-above-rated", ("idle_speed_rpm = 1000", "idle_speed_rpm = 3000"), "rated_speed_rpm"),
    ("displacement-text", ("pump_displacement_cc_per_rev = 14 ", 'pump_displacement_cc_per_rev = "14" '),
     "pump_displacement_cc_per_rev"),
    ("integer-5000-digits", ("rated_power_kw = 25.4", "rated_power_kw = 1" + "0" * 5000), "4300 digits"),
]


def machine_text(replacement):
    old, new = replacement
    assert old in SPEC
    return SPEC.replace(old, new)


#: (name, command-line arguments, pattern of the one-line refusal); {tmp} is a writable directory.
OVER_BUDGET = [
    ("range-1e300", ["map", "--engine-speed", "0:1e300:1e-10", "--displacement", "0:100:10"], r"has inf points"),
    ("map-grid", ["map", "--engine-speed", "1000:2600:0.1", "--displacement", "0:100:0.01"], r"change --engine-speed"),
    ("map-monte-carlo", ["map", "--engine-speed", "1000:2600:1", "--displacement", "0:100:1", "--monte-carlo", "500"],
     r"500 draws.*--monte-carlo"),
    ("optimum-search", ["optimum", "--travel-speed", "0.1:1:0.00001", "--engine-speed", "1000:2600:0.01"],
     r"optimum search needs .*--engine-speed"),
    ("regression", ["regression", "--engine-speed", "1000:2600:0.01", "--displacement", "0:100:0.01"],
     r"the map needs .* points"),
    ("duty-cycle-step", ["duty-cycle", "--log", str(EXAMPLE_LOG), "--step-s", "1e-12"], r"steps.*--step-s"),
    ("compare-search", ["compare", "{tmp}/a.toml", "--travel-speed", "0.1:1:0.0001", "--engine-speed", "1000:2600:0.001"],
     r"optimum search needs"),
]

#: (name, command-line arguments, files to write in {tmp} first, pattern of the one-line refusal)
REFUSED_REQUESTS = [
    ("out-is-a-directory", ["map", "--engine-speed", "1000:2600:800", "--displacement", "0:100:50", "--out", "{tmp}"], {},
     r"cannot (read or )?write it \(Is a directory\)"),
    ("out-in-missing-folder", ["map", "--engine-speed", "1000:2600:800", "--displacement", "0:100:50", "--out",
                               "{tmp}/missing/x.csv"], {}, r"cannot (read or )?write"),
    ("json-5000-digits", ["optimum", "--calibration", "{tmp}/c.json", "--travel-speed", "0.5:0.5:1"],
     {"c.json": '{"schema_version": 1' + "0" * 5000 + "}"}, r"4300 digits"),
    ("json-deep", ["optimum", "--calibration", "{tmp}/c.json", "--travel-speed", "0.5:0.5:1"],
     {"c.json": "[" * 100_000}, r"nested too deeply"),
    ("toml-10-400", ["optimum", "--scenario", "{tmp}/s.toml", "--travel-speed", "0.5:0.5:1"],
     {"s.toml": "[hydraulics]\npressure_bar = 1" + "0" * 400 + "\n"}, r"hydraulics.pressure_bar = 1000.* is not a number"),
    ("toml-deep", ["optimum", "--scenario", "{tmp}/s.toml", "--travel-speed", "0.5:0.5:1"],
     {"s.toml": "a = " + "[" * 100_000}, r"nested too deeply"),
    ("scenario-name-long", ["optimum", "--scenario", "{tmp}/s.toml", "--travel-speed", "0.5:0.5:1"],
     {"s.toml": 'name = "' + "x" * 5000 + '"\n'}, r"at most 200 characters"),
    ("log-1e300-hz", ["logs", "summarize", "{tmp}/log.csv"],
     {"log.csv": "time_s,engine_speed_rpm\n" + "".join(f"{i}e-300,2000\n" for i in range(50))}, r"sampling rate is 1e\+300"),
    ("calibration-impossible", ["optimum", "--calibration", "{tmp}/c.json", "--travel-speed", "0.5:0.5:1"],
     {"c.json": calibration_text(_set("hst.correction_factor", 50.0))}, r"hst.correction_factor"),
]

#: (name, command-line arguments argparse refuses, pattern of the one-line refusal)
ARGUMENT_REFUSALS = [
    ("no-command", [], r"^python -m collector_model: error: the following arguments are required: COMMAND \(see "
                       r"'python -m collector_model --help'\)$"),
    ("unknown-command", ["calibrat"], r"invalid choice: 'calibrat'"),
    ("unknown-option", ["validate", "--frobnicate"],
     r"^python -m collector_model validate: error: unrecognized arguments: --frobnicate "
     r"\(see 'python -m collector_model validate --help'\)$"),
    ("seed-not-int", ["map", "--engine-speed", "1:2:1", "--displacement", "0:1:1", "--seed", "x"],
     r"map: error: argument --seed: seed 'x' is not an integer"),
    ("seed-negative", ["validate", "--monte-carlo", "10", "--seed", "-1"], r"argument --seed: seed -1 is out of range"),
    ("seed-fraction", ["validate", "--seed", "2.5"], r"argument --seed: seed '2.5' is not an integer"),
    ("seed-2-64", ["validate", "--seed", str(2**64)], r"argument --seed: seed 18446744073709551616 is out of range"),
    ("bad-choice", ["calibrate", "--willans-source", "magic"], r"argument --willans-source: invalid choice: 'magic'"),
    ("png-quantity", ["map", "--engine-speed", "1:2:1", "--displacement", "0:1:1", "--quantity", "<b>x</b>"],
     r"argument --quantity: invalid choice"),
    ("float-type", ["duty-cycle", "--step-s", "fast"], r"duty-cycle: error: argument --step-s: invalid float value: 'fast'"),
    ("int-type", ["map", "--monte-carlo", "many"], r"argument --monte-carlo: invalid int value: 'many'"),
    ("missing-required", ["map", "--engine-speed", "1:2:1"], r"the following arguments are required: --displacement"),
    ("missing-value", ["optimum", "--travel-speed"], r"argument --travel-speed: expected one argument"),
    ("compare-no-scenarios", ["compare", "--travel-speed", "0.5:0.5:1"], r"compare: error: the following arguments are "
                                                                         r"required: S\.toml"),
    ("logs-no-action", ["logs"], r"logs: error: the following arguments are required"),
    ("logs-summarize-unknown", ["logs", "summarize", "x.csv", "--bogus"],
     r"logs summarize: error: unrecognized arguments: --bogus \(see 'python -m collector_model logs summarize --help'\)"),
    ("logs-synth-no-out", ["logs", "synth"], r"logs synth: error: the following arguments are required: --out"),
    ("projects-unknown-action", ["projects", "explode"], r"projects: error: argument ACTION: invalid choice: 'explode'"),
    ("projects-show-no-name", ["projects", "show"], r"projects show: error: the following arguments are required"),
    ("design-no-vary", ["optimise-design"], r"optimise-design: error: the following arguments are required: --vary"),
    ("newline-in-value", ["map", "--monte-carlo", "1\n2"], r"invalid int value: '1\\n2'"),
]

#: Strings that are markup in Markdown, KaTeX or Plotly's HTML subset.
HOSTILE_STRINGS = [
    "![x](http://evil.example/x.png)",
    "[click](http://evil.example)",
    "<img src=x onerror=alert(1)>",
    "<b>bold</b> <span style='color:red'>red</span>",
    "$\\frac{1}{0}$ and $$x^2$$",
    "`code` ``` break",
    "**bold** __bold__ _it_ ~~strike~~",
    ":red[coloured] :material/home:",
    "http://evil.example/autolink www.evil.example",
    "# heading\n- list\n> quote\n1. number",
    "a\u2028b\x00c\u202ed",
]


# ---------------------------------------------------------------------------------------------
# Hostile names: what a user names (scenario, project, file, column, log channel, machine) shown as text
# ---------------------------------------------------------------------------------------------

#: Markup that would render bold, coloured, struck, as code, a formula, a tag or a link, or fetch an image from
#: elsewhere, if a name were shown as Markdown (the scenario name of the first confirmed case leads).
NAME_MARKUP = ("**BOLD** ![x](http://host.invalid/p.png) :red[RED] $k^2$ <b>tag</b> [link](http://host.invalid) "
               "~~strike~~ `code` :material/home: <img src=x onerror=alert(1)>")


#: The same for a file name, without '/' (a browser sends the name without folders; the pages show the rest).
FILE_NAME_MARKUP = (NAME_MARKUP.replace("http://host.invalid/p.png", "http:host.invalid").replace("http://", "")
                    .replace(":material/home:", ":material_home:").replace("</b>", "<b>"))
assert "/" not in FILE_NAME_MARKUP


def hostile_name(thing):
    """A name for ``thing`` ("SCENARIO", "FILE", ...) carrying :data:`NAME_MARKUP` (:data:`FILE_NAME_MARKUP` for
    files) and the marker ``EVIL-thing``, by which a test finds where it is shown."""
    return f"EVIL-{thing} {FILE_NAME_MARKUP if thing in FILE_THINGS else NAME_MARKUP}"


FILE_THINGS = {"FILE", "LOG", "MACHINE", "CALIBRATION"}
#: Hostile names, one per thing a user names.
HOSTILE_NAMES = {thing: hostile_name(thing) for thing in ("SCENARIO", "PROJECT", "FILE", "COLUMN", "LOG", "CHANNEL",
                                                          "MACHINE", "CALIBRATION")}
#: Names a terminal would obey: set the window title and clear the screen, reorder the line (bidirectional
#: overrides, isolates and marks), or act on C1 controls.
TERMINAL_NAMES = [
    "field \x1b]0;title\x07\x1b[2J done",
    "abc \u202egnp.exe\u202c \u2066iso\u2069 \u200emark\u200f \u061carabic",
    "c1 \x9b31m red \x85 next \x7f del \x08 back",
]
