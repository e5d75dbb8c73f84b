"""The exceptions users see: problems with their input, told one line each."""

from __future__ import annotations


class EmberError(Exception):
    """Bad input (a scene parameter, a CLI argument, an output path).

    The CLI prints it as ``error: <message>`` and exits with code 2; the
    message must be one line and name the offending value.
    """

    @property
    def problems(self) -> list[str]:
        """The one-line messages this error carries (one here)."""
        return [str(self)]


class EmberErrors(EmberError):
    """Several problems found together; the CLI prints one ``error:`` line for each."""

    def __init__(self, problems: list[str]):
        self._problems = [str(p) for p in problems]
        super().__init__("; ".join(self._problems))

    @property
    def problems(self) -> list[str]:
        return list(self._problems)


class UnknownParameter(EmberError, TypeError):
    """A keyword or parameter name that does not exist; the message suggests the nearest one.

    Also a :class:`TypeError`, which is what Python raises for an unexpected
    keyword argument.
    """


class EffectError(EmberError):
    """A user's effect module failed to load or to make its scene.

    ``details`` is the traceback, cut to the frames in the user's own file.
    """

    def __init__(self, message: str, details: str = ""):
        super().__init__(message)
        self.details = details


def raise_all(problems: list[str]) -> None:
    """Raise :class:`EmberErrors` if ``problems`` is not empty (one error: plain :class:`EmberError`)."""
    if len(problems) == 1:
        raise EmberError(problems[0])
    if problems:
        raise EmberErrors(problems)
