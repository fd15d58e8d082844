"""``python -m escape``: the same as the ``escape`` command (``escape.cli.main``)."""

import sys

from .cli import main

sys.exit(main())
