"""What the benchmark scripts share: importing the plugin package from the repository, the
peak-memory and load readings, and the machine line printed under each table."""
import os
import platform
import resource
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
from bootstrap import import_package  # noqa: E402,F401 (the benchmarks' way in)


def load_average():
    """The 1, 5 and 15 minute load averages, as printed beside a timing taken on a shared machine."""
    return "{:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def maxrss_mb():
    """This process's peak resident memory in MB (2**20 bytes; Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def machine_line():
    import numpy as np
    import scipy

    model = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        nproc = len(os.sched_getaffinity(0))
    except AttributeError:
        nproc = os.cpu_count()
    return (f"Machine: nproc={nproc}, CPU: {model}, Python {platform.python_version()} "
            f"({sys.executable}), numpy {np.__version__}, scipy {scipy.__version__}")
