"""``python -m lindelta``: the same as the ``lindelta`` command."""

import sys

from .cli import main

sys.exit(main())
