"""The refusal of a motion to a pose outside the comfortable ranges: which joints, where, and the way out."""

from __future__ import annotations

from armd.arm import Arm
from armd.errors import UnreachableError
from armd.ik.result import IKResult
from armd.spec import joint_range_text, joint_value_text


def uncomfortable_error(arm: Arm, result: IKResult, method: str = "reach") -> UnreachableError:
    """-32001 for a solution that puts joints outside their comfortable range (``comfort:`` in the
    config): the message names each joint, its angle and its range; ``data`` has them too
    (``uncomfortable``: joint, value, comfort [lower, upper]), with ``q`` and ``closest_distance``."""
    joints = {joint.name: joint for joint in arm.spec.joints}
    details = []
    texts = []
    for name in result.uncomfortable:
        joint = joints[name]
        comfort = joint.comfort
        assert comfort is not None  # only a joint with a comfortable range can be outside it
        value = float(result.q[arm.joint_names.index(name)])
        details.append({"joint": name, "value": value, "comfort": [comfort.lower, comfort.upper]})
        texts.append(
            f"{name} at {joint_value_text(value, joint.type)} "
            f"(comfortable {joint_range_text(comfort.lower, comfort.upper, joint.type)})"
        )
    message = (
        f"{method}: the target needs {', '.join(texts)}, outside the comfortable range that the config "
        "declares; nothing moved (allow_uncomfortable: true, or armd reach --allow-uncomfortable, moves there)"
    )
    data = {
        "uncomfortable": details,
        "closest_distance": float(result.position_error),
        "q": [float(x) for x in result.q],
    }
    return UnreachableError(message, data)
