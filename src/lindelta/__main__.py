"""``python -m lindelta``: the same as the ``lindelta`` command, through the
same entry point (``_lindelta_main``: a Ctrl-C while it starts or after the
command has returned gives no traceback). The package has been imported
before this file runs, which is cheap (its names are imported on first use)."""

import sys

from _lindelta_main import main

sys.exit(main())
