"""``python -m timebound.cli``: the ``timebound`` command."""

import sys

from . import main

sys.exit(main())
