"""``python -m nsvctl``: the ``nsvctl`` command line (:func:`nsvctl.cli.main`)."""

import sys

from .cli import main

sys.exit(main())
