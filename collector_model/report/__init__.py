"""The report an engineer hands over: one self-contained HTML file (and its PDF) of a project."""

from collector_model.report.build import REPORT_MAP_RESOLUTION, REPORT_MONTE_CARLO_DRAWS, build_report
from collector_model.report.content import SECTIONS, Figure, Items, Report, Section, Table, Text
from collector_model.report.pdf import PdfUnavailable, html_to_pdf
from collector_model.report.render import render_html

__all__ = ["REPORT_MAP_RESOLUTION", "REPORT_MONTE_CARLO_DRAWS", "SECTIONS", "Figure", "Items", "PdfUnavailable", "Report",
           "Section", "Table", "Text", "build_report", "html_to_pdf", "render_html"]
