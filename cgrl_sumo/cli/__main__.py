"""``python -m cgrl_sumo.cli``: the ``cgrl-sumo`` command."""

import sys

from cgrl_sumo.cli import main

sys.exit(main())
