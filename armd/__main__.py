"""``python -m armd``: the same as the ``armd`` command."""

import sys

from armd.cli.main import main

sys.exit(main())
