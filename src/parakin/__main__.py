"""``python -m parakin`` is the ``parakin`` command."""

import sys

from .cli import main

sys.exit(main())
