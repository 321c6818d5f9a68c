"""gwtool: reinforcement-learning guidewire navigation on the rodsim discrete-elastic-rod simulator."""

__version__ = "0.1.0"
