"""BabbleLab: human–robot mutual learning experiments with differential outcomes training."""

__version__ = "0.1.0"
