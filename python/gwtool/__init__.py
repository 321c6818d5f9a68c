"""gwtool: reinforcement-learning guidewire navigation on the rodsim discrete-elastic-rod simulator."""

import os

# OpenMP threads that sleep when idle instead of spinning: with `threads: 2` on a 2-core machine
# that also runs the simulator, spinning workers would take the simulator's core between updates.
# Set before torch loads libgomp, which reads it once; a value the user exported wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from gwtool.registration import register_on_import  # noqa: E402

__version__ = "0.1.0"

register_on_import()  # gymnasium.make("gwtool/Guidewire-v0") works after `import gwtool` (Gymnasium loads lazily)
