"""Where the bus benchmarks run: the busy-polling host on one CPU, the simulator on another.

Read once, when first imported, from the CPUs the process may use. It is a module of its own so
that ``bus_bench.py --hal`` (which imports ``bus_bench`` a second time, through ``hal_bench``,
after pinning itself to one CPU) still gives the simulator the other CPU.
"""

from __future__ import annotations

import os

_ALLOWED = sorted(os.sched_getaffinity(0))
HOST_CPUS, SIM_CPUS = ({_ALLOWED[0]}, {_ALLOWED[1]}) if len(_ALLOWED) > 1 else (None, None)
"""The SDK busy-polls: keep it and the simulator on different CPUs when there are two."""
