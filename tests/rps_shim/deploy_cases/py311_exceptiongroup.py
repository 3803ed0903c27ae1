"""Fixture: raises an ExceptionGroup (Python 3.11+; the server runs 3.10)."""


def fail_all(errors: list[Exception]) -> None:
    """Raise every error at once."""
    raise ExceptionGroup("several failures", errors)  # noqa: F821 (3.11 builtin)


print("defined", fail_all.__name__)
