"""One exception tree for reachplan.

Every error carries a stable ``code`` string, a human message and, where the fault lies in an
input, the ``field`` that holds it (a dotted path such as ``obstacles[3].size``). The service maps
the classes to HTTP statuses in one place; library code raises, it never returns None for failure.
Messages never contain server paths or native library messages.
"""

from __future__ import annotations

__all__ = [
    "InvalidInputError",
    "InvalidRobotError",
    "ReachplanError",
    "ResourceLimitError",
    "RobotInUseError",
    "StorageFullError",
    "UnknownRobotError",
]


class ReachplanError(Exception):
    """Base class: ``code`` is stable and machine-readable, ``field`` names the bad input."""

    code: str = "internal_error"

    def __init__(self, message: str, *, field: str | None = None, code: str | None = None):
        super().__init__(message)
        self.message = message
        self.field = field
        if code is not None:
            self.code = code

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message

    def at(self, prefix: str) -> ReachplanError:
        """Prefix the field path, for errors raised by a nested validator."""
        self.field = f"{prefix}.{self.field}" if self.field else prefix
        return self


class InvalidInputError(ReachplanError, ValueError):
    """A value is malformed, out of range or inconsistent with the rest of the request."""

    code = "invalid_input"


class InvalidRobotError(InvalidInputError):
    """A robot description (URDF, SRDF, meshes, joint selection) cannot be used safely."""

    code = "invalid_robot"


class UnknownRobotError(ReachplanError, LookupError):
    """The robot name or id is not registered."""

    code = "unknown_robot"


class ResourceLimitError(InvalidInputError):
    """The input is well-formed but larger than the service's stated bounds."""

    code = "too_large"


class StorageFullError(ReachplanError):
    """Storing an upload would pass the store's quota (robots or bytes); nothing was stored."""

    code = "storage_full"


class RobotInUseError(ReachplanError):
    """The robot cannot be removed (a built-in one)."""

    code = "builtin_robot"
