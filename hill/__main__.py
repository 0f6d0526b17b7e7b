"""``python -m hill``: the same as the ``hill`` command."""

import sys

from .cli import main

sys.exit(main())
