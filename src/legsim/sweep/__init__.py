"""Sweeps and sensitivity studies: many runs of one scenario with changed keys.

``design`` reads a sweep file and lists its run points, ``runner`` executes them on a process
pool or a Dask cluster into one results table, ``sensitivity`` ranks the uncertain tissue
parameters of the model file with SALib.
"""

from legsim.sweep.design import Plan, SweepError, load_sweep
from legsim.sweep.runner import run_sweep

__all__ = ["Plan", "SweepError", "load_sweep", "run_sweep"]
