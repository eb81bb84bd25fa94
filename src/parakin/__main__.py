"""``python -m parakin`` is the ``parakin`` command."""

import sys

from parakin.cli.app import main

sys.exit(main())
