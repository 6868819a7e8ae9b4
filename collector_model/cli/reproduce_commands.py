"""``reproduce``: the source article's published numbers and statements, each with the tool's value and a verdict."""

from __future__ import annotations

import json


def cmd_reproduce(args):
    from collector_model.studies.reproduction import reproduce

    report = reproduce()
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, allow_nan=False))
    elif args.markdown:
        print(report.to_markdown(), end="")
    else:
        frame = report.to_frame()
        for column in ("published", "computed"):
            frame[column] = [_cell(v) for v in frame[column]]
        print(frame[["key", "published", "computed", "tolerance", "unit", "verdict"]].to_string(index=False))
        counts = report.to_dict()["counts"]
        print("\n" + ", ".join(f"{n} {v}" for v, n in counts.items()))
        for c in report.claims:
            if c.verdict != "holds":
                print(f"\n{c.key} ({c.verdict}): {c.reason}")
    return 0


def _cell(value):
    if isinstance(value, tuple):
        return f"{value[0]:.4g}-{value[1]:.4g}"
    return "" if value is None else f"{value:.4g}" if isinstance(value, float) else str(value)


def add_reproduce(p):
    """Add the options and handler of ``reproduce`` to its parser (the main command line's)."""
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print the claims as JSON")
    out.add_argument("--markdown", action="store_true", help="print the report as Markdown (docs/reproduction.md)")
    p.set_defaults(func=cmd_reproduce)
