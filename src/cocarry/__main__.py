"""``python -m cocarry`` is the ``cocarry`` command."""

import os
import sys

try:
    from .cli import console_main
except KeyboardInterrupt:  # Ctrl-C before main() is running: quietly, like inside it
    print("cocarry: interrupted by SIGINT (Ctrl-C)", file=sys.stderr)
    sys.stderr.flush()
    # end here: the interpreter's shutdown after an import interrupted half-way once ended the
    # process by SIGINT (status -2) instead of 130 (seen once on a fresh clone)
    os._exit(130)

sys.exit(console_main())
