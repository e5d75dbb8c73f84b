"""The one exception type users see: a problem with their input, told in one line."""


class EmberError(Exception):
    """Bad input (a scene parameter, a CLI argument, an output path).

    The CLI prints it as ``error: <message>`` and exits with code 2; the
    message must be one line and name the offending value.
    """
