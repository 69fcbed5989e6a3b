"""``python -m rlcourse`` runs the command line."""

import sys

from rlcourse.cli import main

sys.exit(main())
