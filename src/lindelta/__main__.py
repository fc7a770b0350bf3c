"""``python -m lindelta``: the same as the ``lindelta`` command, through the
same entry point (``_lindelta_main``: a Ctrl-C while it starts or after the
command has returned gives no traceback). The package itself has been
imported before this file runs, so a Ctrl-C during that import can still end
in a traceback here; the ``lindelta`` console script guards that too."""

import sys

from _lindelta_main import main

sys.exit(main())
