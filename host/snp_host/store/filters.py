"""Filter values for TrialStore queries beyond plain equality (no imports: the
orchestrator and the store import each other's packages)."""


class _Null:
    """Filter value meaning "column IS NULL" (None already means "no filter")."""

    def __repr__(self) -> str:
        return "NULL"


NULL = _Null()
