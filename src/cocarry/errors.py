"""Project-wide exceptions.

Every error that is the *user's* fault (bad arguments, malformed files, impossible parameters)
is a :class:`CocarryError` subclass of :class:`ValueError`, so callers can catch ``ValueError``
and the CLI can turn it into a one-line message.
"""


class CocarryError(ValueError):
    """Bad input to a cocarry function: the message names the problem."""


class DataFormatError(CocarryError):
    """A file could not be read because its content does not match the expected format."""
