"""``python -m mdcpp_sim.cli``: the ``mdcpp`` command (how spawned agents are started)."""

import sys

from mdcpp_sim.cli import main

sys.exit(main())
