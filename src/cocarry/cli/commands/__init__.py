"""One module per ``cocarry`` sub-command (see :mod:`cocarry.cli`)."""
