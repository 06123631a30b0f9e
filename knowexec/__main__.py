"""``python -m knowexec`` is the ``knowexec`` command."""
import sys

from knowexec.executive.cli import main

sys.exit(main())
