"""The project's exception hierarchy.

Every error the library raises on purpose derives from :class:`EmulatorError`, so a
command-line tool can turn it into one clear line and an exit code. ``plant`` is the
lowest layer, so the hierarchy lives here and the other packages import it.
"""

from __future__ import annotations


class EmulatorError(Exception):
    """Base class of every error this project raises on purpose."""


class ConfigError(EmulatorError, ValueError):
    """A configuration value (YAML, CLI flag, parameter) is missing, malformed or out of range."""


class SimulationError(EmulatorError, ArithmeticError):
    """A simulation produced or received a non-finite value, or was asked something impossible."""
