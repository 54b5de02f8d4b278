"""Exceptions raised by vbi_bridge (the native layer raises these classes)."""

from __future__ import annotations

from typing import Any, Optional


class VbiError(Exception):
    """Any failure of vbi (the message says what and where)."""

    def __init__(self, message: str, **attrs: Any) -> None:
        super().__init__(message)
        self.message = message
        for k, v in attrs.items():
            setattr(self, k, v)


class ScenarioError(VbiError, ValueError):
    """A scenario (or an override) was refused.

    Attributes: ``file`` (the scenario file), ``key`` (the dotted key of the
    first error, e.g. ``vehicle.mass``), ``value`` (as written), ``allowed``
    (the allowed range, with units) and ``errors`` (every error, as dicts with
    ``key``, ``value``, ``allowed``). ``key`` is None for syntax errors, whose
    message names the place.
    """

    file: Optional[str]
    key: Optional[str]
    value: Optional[str]
    allowed: Optional[str]
    errors: list

    def __init__(
        self,
        message: str,
        file: Optional[str] = None,
        key: Optional[str] = None,
        value: Optional[str] = None,
        allowed: Optional[str] = None,
        errors: Optional[list] = None,
    ) -> None:
        super().__init__(message)
        self.file = file
        self.key = key
        self.value = value
        self.allowed = allowed
        self.errors = list(errors or [])


class RunError(VbiError):
    """A run could not start or could not be post-processed."""


class RunFailed(VbiError):
    """A run stopped early (non-convergence, a crashed slave).

    ``result`` holds the partial :class:`vbi_bridge.Run` (its files are in
    ``result.out``).
    """

    def __init__(self, message: str, result: Any = None) -> None:
        super().__init__(message)
        self.result = result


class SweepError(VbiError):
    """A sweep file or its results were refused (``file`` names it)."""

    def __init__(self, message: str, file: Optional[str] = None) -> None:
        super().__init__(message)
        self.file = file


class RoadError(VbiError, ValueError):
    """A road profile could not be generated or classified."""
