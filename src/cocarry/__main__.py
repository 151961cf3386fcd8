"""``python -m cocarry`` is the ``cocarry`` command."""

import sys

try:
    from .cli import console_main
except KeyboardInterrupt:  # Ctrl-C before main() is running: quietly, like inside it
    print("cocarry: interrupted by SIGINT (Ctrl-C)", file=sys.stderr)
    sys.exit(130)

sys.exit(console_main())
