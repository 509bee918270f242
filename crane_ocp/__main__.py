"""``python -m crane_ocp`` runs the ``crane-ocp`` command."""

import sys

from crane_ocp.cli.main import main

sys.exit(main())
