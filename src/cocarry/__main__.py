"""``python -m cocarry`` is the ``cocarry`` command."""

import sys

from .cli import console_main

sys.exit(console_main())
