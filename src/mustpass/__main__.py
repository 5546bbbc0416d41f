"""``python -m mustpass``: the ``mustpass`` command."""

import sys

from mustpass.cli import main

sys.exit(main())
