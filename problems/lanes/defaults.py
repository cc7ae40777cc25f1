"""The lane family's budgets on its size knobs, in one light module: the CLI's ``--help``
reads them without loading networkx, and the generator refuses the same sizes."""

__all__ = ["MAX_TRAJECTORIES", "MAX_STEPS", "MAX_SAMPLES", "MAX_BLOCKS", "MAX_PATHS"]

# Beyond these a run is hours or gigabytes, not the cost of a mistake.
MAX_TRAJECTORIES = 100_000
MAX_STEPS = 100_000  # almost three hours at 10 Hz
MAX_SAMPLES = 20_000_000  # trajectories x steps in one folder: about a GiB of JSON
MAX_BLOCKS = 50
MAX_PATHS = 1000
