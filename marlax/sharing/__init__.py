"""Parameter sharing as data: an assignment ``agent -> parameter set``."""

from marlax.sharing.assignment import SCHEMES, Assignment, resolve

__all__ = ["SCHEMES", "Assignment", "resolve"]
