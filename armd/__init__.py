"""armd: a control daemon for serial-bus robot arms (ROBOTIS Dynamixel X-series).

The public names are imported on first use (PEP 562), so that ``import armd.client`` and the CLI
verbs that only talk to the service do not pay for importing NumPy. The helpers this module needs
for that are imported under private names: the package's namespace holds only what ``__all__`` lists.
"""

import importlib as _importlib
import typing as _typing

if _typing.TYPE_CHECKING:
    from armd.arm import Arm, load_arm
    from armd.kinematics.transforms import matrix_to_rpy, rpy_to_matrix

__version__ = "0.1.0"
__all__ = ["Arm", "load_arm", "matrix_to_rpy", "rpy_to_matrix"]

_HOMES = {
    "Arm": "armd.arm",
    "load_arm": "armd.arm",
    "matrix_to_rpy": "armd.kinematics.transforms",
    "rpy_to_matrix": "armd.kinematics.transforms",
}


def __getattr__(name: str) -> object:
    """Import a public name from its module the first time it is asked for."""
    if name not in _HOMES:
        raise AttributeError(f"module 'armd' has no attribute {name!r}")
    value = getattr(_importlib.import_module(_HOMES[name]), name)
    globals()[name] = value
    return value
