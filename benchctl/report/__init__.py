"""One-file HTML reports of a sweep run, a propulsion model or a flight analysis
(``benchctl report``, ``--report`` of ``fit`` and ``flight aero|wind``, and the demo)."""

from benchctl.report.document import (
    Column,
    Figure,
    Item,
    Report,
    Section,
    Table,
    Text,
    Values,
    read_report_data,
    render_html,
    report_data,
    table_frame,
    write_report,
)

__all__ = ["Column", "Figure", "Item", "Report", "Section", "Table", "Text", "Values",
           "read_report_data", "render_html", "report_data", "table_frame", "write_report"]
