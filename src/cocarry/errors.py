"""Project-wide exceptions.

Every error that is the *user's* fault (bad arguments, malformed files, impossible parameters)
is a :class:`CocarryError` subclass of :class:`ValueError`, so callers can catch ``ValueError``
and the CLI can turn it into a one-line message.
"""


class CocarryError(ValueError):
    """Bad input to a cocarry function: the message names the problem."""


class DataFormatError(CocarryError):
    """A file could not be read because its content does not match the expected format."""


class OutputError(CocarryError):
    """An output file or folder could not be written (the message names it and the reason,
    e.g. "No space left on device"); see :mod:`cocarry.outputs`. The CLI exits with status 4."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that the same clean-up runs (the
    robot is stopped, a run folder is marked ``interrupted``); ``signal_name`` says which."""

    signal_name = "SIGTERM"
