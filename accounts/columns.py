"""Column and table names of Django models, for raw SQL (the token lookup, the bridge's history
insert). The stubs type a field's column and a relation's table as optional, since relations and
non-concrete fields have none; these return the name or refuse the field.
"""

from __future__ import annotations

from typing import Any


def column_of(field: Any) -> str:
    """The database column of a concrete field (the stubs also allow relations and None)."""
    name = getattr(field, "column", None)
    if not isinstance(name, str):
        raise TypeError(f"{field!r} has no database column")
    return name


def table_of(model: Any) -> str:
    """The table of a model, such as a many-to-many relation's ``through`` (typed optional)."""
    if model is None:
        raise TypeError("no model: the relation has no table of its own")
    return str(model._meta.db_table)
