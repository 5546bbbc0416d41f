"""``python -m mustpass``."""

import sys

from mustpass.cli import main

sys.exit(main())
