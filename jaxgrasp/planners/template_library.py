"""Moved to :mod:`jaxgrasp.planners.templates.library`; re-exported here for old imports."""

from jaxgrasp.planners.templates.library import (  # noqa: F401  (_ARRAYS: the file's arrays)
    _ARRAYS,
    FORMAT_NAME,
    FORMAT_VERSION,
    TemplateLibrary,
    add_demonstration,
    add_entry,
    compact_failures,
    library_summary,
    load_library,
    new_library,
    record_failure,
    save_library,
)

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "TemplateLibrary",
    "add_demonstration",
    "add_entry",
    "compact_failures",
    "library_summary",
    "load_library",
    "new_library",
    "record_failure",
    "save_library",
]
