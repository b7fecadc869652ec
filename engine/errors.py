"""Errors that reach the user as one clear line.

Every failure a user can fix (bad config, missing file, degenerate geometry, ...) is raised as a
`DoorwayError` subclass whose message names what is wrong and how to fix it. The CLI prints
`error: <message>` and exits non-zero; the traceback only appears with `--debug`.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class DoorwayError(Exception):
    """A user-facing error: `str(err)` is one line naming the cause and the fix."""

    exit_code = 2

    def __init__(self, message: str, *, hint: str | None = None):
        self.message = message
        self.hint = hint
        super().__init__(message if hint is None else f"{message} ({hint})")


class ConfigError(DoorwayError):
    """An unknown key, a wrong type or an impossible value in the configuration."""


class UnknownPluginError(ConfigError):
    """A plugin name that no installed package registers for the stage."""


class PluginLoadError(DoorwayError):
    """A plugin whose entry point or implementation could not be imported."""


class FlowBuildError(DoorwayError):
    """A DAG wired wrongly: a missing producer, a type mismatch, a cycle."""


class StepError(DoorwayError):
    """A step failed while running; its upstream results stay cached."""

    def __init__(self, step: str, cause: BaseException):
        self.step = step
        self.cause = cause
        detail = str(cause) if isinstance(cause, DoorwayError) else f"{type(cause).__name__}: {cause}"
        super().__init__(f"step '{step}' failed: {detail}")


class InputError(DoorwayError):
    """Input data (a file, an image, a depth map, a geometry) that cannot be used as given."""


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """'; did you mean X?' for the closest choice, or '' when nothing is close."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.5)
    return f"; did you mean '{close[0]}'?" if close else ""
