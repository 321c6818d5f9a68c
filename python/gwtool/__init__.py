"""gwtool: reinforcement-learning guidewire navigation on the rodsim discrete-elastic-rod simulator."""

from gwtool.registration import register_on_import

__version__ = "0.1.0"

register_on_import()  # gymnasium.make("gwtool/Guidewire-v0") works after `import gwtool` (Gymnasium loads lazily)
