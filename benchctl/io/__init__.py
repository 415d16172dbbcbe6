"""Files in and out of benchctl: importers of measured propeller data from other sources
(UIUC, Tyto thrust stands) and the fit inputs (a run or an imported table -> the coefficient
table the propulsion fit takes)."""

from __future__ import annotations

from benchctl.io.uiuc import (
    UiucProp,
    list_uiuc_props,
    read_uiuc_file,
    read_uiuc_geometry,
    read_uiuc_prop,
)

__all__ = ["UiucProp", "list_uiuc_props", "read_uiuc_file", "read_uiuc_geometry", "read_uiuc_prop"]
