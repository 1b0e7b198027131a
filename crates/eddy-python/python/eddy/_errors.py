"""The exceptions of eddy: every error the simulator reports, with the CLI's message and the
fields a program needs."""


class EddyError(Exception):
    """Base class of every error eddy raises."""


class SceneError(EddyError, ValueError):
    """A scene that cannot be used: a TOML syntax error, an unknown or mistyped field, a value
    out of its range, an override that does not apply.

    Attributes: ``file`` (the file's name, ``preset NAME`` or ``<string>``), ``line`` and
    ``column`` (1-based, or None when the error is not in the text, e.g. from an override),
    ``field`` (the field's path, ``solver.viscosity`` or ``fluid[1].max``; None for syntax
    errors), ``override`` (the ``key=value`` override it came from, or None) and ``reason``
    (what is wrong and what is allowed, without the location)."""

    def __init__(self, message, file=None, line=None, column=None, field=None, override=None, reason=None):
        super().__init__(message)
        self.file, self.line, self.column, self.field = file, line, column, field
        self.override, self.reason = override, reason


class SimulationError(EddyError, RuntimeError):
    """A simulation that stopped because its state became invalid (it blew up, a solver
    diverged, particles left an open domain). The state is the one after the failed step.

    Attributes: ``kind`` (``non-finite``, ``pressure-solve-diverged``, ``cfl-violation``,
    ``time-step-too-small`` or ``escaped``), ``step``, ``time`` (s) and ``hint`` (what to
    change)."""

    def __init__(self, message, kind=None, step=None, time=None, hint=None):
        super().__init__(message)
        self.kind, self.step, self.time, self.hint = kind, step, time, hint


class StateError(EddyError, ValueError):
    """Arrays given to ``set_positions`` / ``set_velocities`` (or another argument) that do
    not fit the simulation: wrong shape, non-finite values, positions outside the domain."""


class FileError(EddyError, OSError):
    """A file that cannot be read or written (a checkpoint of another scene, a full disk)."""


class InternalError(EddyError, RuntimeError):
    """A bug in eddy caught at the boundary (a Rust panic): the interpreter goes on."""


for _class in (EddyError, SceneError, SimulationError, StateError, FileError, InternalError):
    _class.__module__ = "eddy"
