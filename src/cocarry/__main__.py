"""``python -m cocarry`` is the ``cocarry`` command."""

import sys

from .cli import main

sys.exit(main())
