"""``armd urdf2yaml``: a URDF chain → a commented armd YAML config, for the user to add the servo mapping.

``urdf_to_yaml`` imports the chain (``urdf_reader``) and writes it (``yaml_writer``) under a
header that says where it came from, what the user must still do (the servos, marked ``TODO servo``)
and what the URDF did not say and was chosen (acceleration limits, rest pose, approach axis), and
with the import's notes beside the joints they concern.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

from armd.description.urdf_reader import ACCELERATION_TIME, UrdfImport, read_urdf
from armd.description.yaml_reader import SERVO_ID_MAX
from armd.description.yaml_writer import DEFAULT_SERVO_MODEL, TODO_SERVO, spec_to_yaml
from armd.dynamixel.models import MODEL_NUMBERS
from armd.spec import ArmSpec, ServoSpec


def urdf_to_yaml(
    path: str | Path,
    *,
    base: str,
    tip: str,
    servo_ids: Sequence[int] | None = None,
    servo_model: str = DEFAULT_SERVO_MODEL,
) -> str:
    """A commented armd YAML config of the chain from ``base`` to ``tip``, for the user to finish.

    Without ``servo_ids`` every joint's servo is left commented out and marked ``TODO servo``; with
    them (one bus id per joint, in chain order, all of ``servo_model``) the servos are written with
    offset 0 and direction 1, and the header says to calibrate them.
    """
    return import_to_yaml(read_urdf(path, base=base, tip=tip), servo_ids=servo_ids, servo_model=servo_model)


def import_to_yaml(
    imported: UrdfImport, *, servo_ids: Sequence[int] | None = None, servo_model: str = DEFAULT_SERVO_MODEL
) -> str:
    """The YAML config of an import already made (see ``urdf_to_yaml``), its notes as comments."""
    spec = imported.spec if servo_ids is None else with_servos(imported.spec, servo_ids, servo_model)
    return spec_to_yaml(
        spec,
        header=_yaml_header(imported, servo_ids),
        joint_notes=imported.joint_notes,
        tool_notes=imported.tool_notes,
        allow_notes=[imported.contacts.allow_comment] if imported.contacts.allowed else [],
    )


def with_servos(spec: ArmSpec, servo_ids: Sequence[int], model: str) -> ArmSpec:
    """The spec with one servo per joint: the given bus ids in joint order, one model, offset 0, direction 1.

    Raises ValueError naming what is wrong with the ids or the model.
    """
    ids = list(servo_ids)
    if len(ids) != spec.dof:
        raise ValueError(f"{len(ids)} servo ids for {spec.dof} joints ({', '.join(spec.joint_names)})")
    bad = [i for i in ids if not 0 <= i <= SERVO_ID_MAX]
    if bad:
        raise ValueError(f"servo ids must be in 0..{SERVO_ID_MAX}, got {', '.join(map(str, bad))}")
    if len(set(ids)) != len(ids):
        raise ValueError(f"servo ids must differ, got {', '.join(map(str, ids))}")
    if model not in MODEL_NUMBERS:
        raise ValueError(f"unknown servo model {model!r}; known: {', '.join(MODEL_NUMBERS)}")
    joints = tuple(
        dataclasses.replace(joint, servos=(ServoSpec(id=servo_id, model=model),))
        for joint, servo_id in zip(spec.joints, ids, strict=True)
    )
    return dataclasses.replace(spec, joints=joints)


def _yaml_header(imported: UrdfImport, servo_ids: Sequence[int] | None) -> list[str]:
    """The comment block opening urdf2yaml's output: where it came from, what to do, what was guessed."""
    spec = imported.spec
    lines = [
        f"{spec.name}: an armd arm config written by `armd urdf2yaml` from {Path(spec.source).name},",
        f"the chain {spec.base} → {spec.tool.name}. Units: m, rad, s (angles may also be written like -90deg).",
        "The numbers are the URDF's, written in full, so this file's FK is the URDF's.",
        "",
    ]
    if servo_ids is None:
        lines += [
            f"{TODO_SERVO}: each joint's servo line below is commented out. Fill in its bus id, model,",
            "offset and direction (and `shadows:` for a second servo on the joint), uncomment it, and",
            "run `armd check` on this file: armd drives no servo before then.",
        ]
    else:
        lines += [
            f"CHECK servos: ids {', '.join(map(str, servo_ids))} were given in joint order, with offset 0 and",
            "direction 1: calibrate each servo's offset and direction before moving the arm.",
        ]
    approach = (
        "the direction from the last joint to the tool frame"
        if any(spec.tool.origin.xyz)
        else "armd's default: the tool sits on the last joint and the URDF gives no hint"
    )
    lines += [
        "",
        "What the URDF does not say, and so was chosen here (check each):",
        f"- acceleration limits: velocity / {ACCELERATION_TIME!r} s (full speed in that time). The velocity",
        "  limits are the URDF's, often a servo's no-load speed: lower both for a loaded arm.",
        "- rest: every joint at 0, clipped into its limits; make it a safe pose of your arm.",
        f"- tool approach axis: {approach}.",
    ]
    warnings = imported.contacts.warnings()
    if warnings:
        lines += ["", "Look at these in the collision model (`armd check` on this file shows it):"]
        lines += [f"- {warning}." for warning in warnings]
    if imported.notes:
        lines += [
            "",
            "Left out of the chain (a gripper gets a `gripper:` section, see armd's README):",
            *(f"- {note}." for note in imported.notes),
        ]
    return lines
