"""``python -m qvsym`` runs the command line."""

import sys

from qvsym.cli import main

sys.exit(main())
