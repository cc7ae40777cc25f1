"""``python -m qvision.cli``."""

import sys

from qvision.cli import main

sys.exit(main())
