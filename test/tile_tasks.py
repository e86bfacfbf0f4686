"""Tiles for test_tiles.py, in a module of their own that the test's Dask workers import (the
scheduler and workers unpickle a task's function by its module name)."""
import os
import time


def slow_square(value):
    """Its worker's pid and value², after long enough for a worker to be killed meanwhile."""
    if value == 3:
        raise ValueError("tile 3 cannot register")
    time.sleep(0.4)
    return os.getpid(), value * value
