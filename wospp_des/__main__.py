"""``python -m wospp_des`` runs the ``wospp`` command line."""

import sys

from wospp_des.cli import main

sys.exit(main())
