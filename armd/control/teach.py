"""Teaching by hand: which joints go limp, and how their setpoints follow the hand so that nothing jumps.

While teaching, the chosen joints' servos are torqued off and the control loop sets their
setpoints to the measured positions every cycle, before the fault checks and the write: the
following-error check sees no lag, and when teaching ends the goal already is where the hand left
the joint. The joints not chosen keep holding (by default the base, which carries the rest).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from armd.arm import Arm
from armd.errors import InvalidParam, TorqueOffError


def teach_joints(arm: Arm, names: Sequence[str] | None) -> tuple[int, ...]:
    """The indices of the joints to make limp: ``names`` (None: every joint but the base, the first).

    InvalidParam("joints") for an unknown or repeated name, or an empty choice.
    """
    if names is None:
        if arm.dof < 2:
            raise InvalidParam("joints", "this arm has only a base joint; name the joints to teach")
        return tuple(range(1, arm.dof))
    known = list(arm.joint_names)
    indices = []
    for name in names:
        if name not in known:
            raise InvalidParam("joints", f"unknown joint {name!r} (joints: {', '.join(known)})")
        if known.index(name) in indices:
            raise InvalidParam("joints", f"joint {name!r} is named twice")
        indices.append(known.index(name))
    if not indices:
        raise InvalidParam("joints", "name at least one joint")
    return tuple(sorted(indices))


def follow_hand(setpoint: np.ndarray, measured: np.ndarray, limp: tuple[int, ...]) -> np.ndarray:
    """``setpoint`` with each limp joint set to its measured position (where the servo answered)."""
    followed = setpoint.copy()
    for i in limp:
        if np.isfinite(measured[i]):
            followed[i] = measured[i]
    return followed


def limp_error(arm: Arm, limp: tuple[int, ...]) -> TorqueOffError:
    """Why a motion is refused while teaching (-32003): the joints that are limp and how to end it."""
    names = ", ".join(arm.joint_names[i] for i in limp)
    return TorqueOffError(
        f"teaching: {names} limp; end teach first (armd teach --stop, or the teach_stop method)",
        {"teaching": [arm.joint_names[i] for i in limp]},
    )
