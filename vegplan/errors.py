"""The small error hierarchy of vegplan.

Every error a user can cause (a bad file, an unknown planner, a malformed option) is a
:class:`VegplanError`; the CLI prints its message on one line and exits non-zero, with no
traceback. Errors that are also ``ValueError``/``KeyError`` keep those bases so that ordinary
``except ValueError`` code keeps working.
"""

from __future__ import annotations

__all__ = [
    "VegplanError",
    "ScenarioError",
    "BridgeError",
    "BeliefFileError",
    "PluginError",
    "UnknownPluginError",
    "PluginOptionError",
    "UnknownPlannerError",
    "PlannerOptionError",
    "InputFileError",
    "OutputFileError",
]


class VegplanError(Exception):
    """Base class of every error caused by user input to vegplan."""


class ScenarioError(VegplanError, ValueError):
    """A scenario file or value is malformed; the message names the file and the item."""


class BridgeError(VegplanError, ValueError):
    """A file or value given to a bridge or a map reader is malformed or unusable; the message
    names the file, the field and the value."""


class BeliefFileError(VegplanError, ValueError):
    """A belief database file is missing, unreadable or malformed; the message names the field."""


class PluginError(VegplanError):
    """The plugin set is inconsistent (for example two plugins claim one planner name), or a
    plugin failed (its factory cannot be imported, its constructor raised)."""


class UnknownPluginError(VegplanError, KeyError):
    """No installed plugin of the kind asked for (planner, simulator or learner) has the requested
    name; the message lists the installed ones, with a "did you mean"."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class PluginOptionError(VegplanError, TypeError):
    """A plugin (planner, simulator or learner) was given an option it does not accept, or a value
    of the wrong kind; the message names the plugin and, for an unknown option, the accepted ones."""


UnknownPlannerError = UnknownPluginError
"""The earlier name of :class:`UnknownPluginError`, kept: the same class, so ``except
UnknownPlannerError`` still catches an unknown simulator or learner too."""

PlannerOptionError = PluginOptionError
"""The earlier name of :class:`PluginOptionError`, kept (the same class)."""


class InputFileError(VegplanError, ValueError):
    """An input file cannot be used as one: missing, not a regular file (a FIFO, a device, a
    folder), larger than :data:`vegplan._io.MAX_INPUT_BYTES`, or a path with a NUL byte.
    Scenario and belief readers raise their own subclasses of this."""


class OutputFileError(VegplanError, OSError):
    """An output file could not be written (no such folder, no permission, disk full).

    The message names the file that was to be written, never the temporary file it is written
    through; ``filename`` is that target, ``errno`` and ``strerror`` the operating system's.
    """

    def __str__(self) -> str:
        return f"cannot write {self.filename}: {self.strerror}"
