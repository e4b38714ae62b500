"""What a URDF import's collision model touches: the pairs it allows for its mesh stand-ins, and a colliding rest.

A mesh becomes a capsule standing in for it (``armd.description.urdf_collision``), and a stand-in
can keep two bodies in contact in every pose; then every IK answer and every motion is refused for
a collision the real arm does not have. So the import surveys its model over the fixed sample
``armd check`` uses (``armd.collision.contact_survey``). A pair in contact in every sampled pose
is allowed (added to ``collision.allow``) when the URDF's own shapes alone (its cylinders, spheres
and boxes, on the same floor) are not: a stand-in keeps it in contact. A pair the URDF's own shapes
keep in contact is left checked and reported. Then the rest pose is checked, with those pairs
allowed, and reported when it collides (``armd check`` refuses such a rest pose).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from armd.collision.contact_survey import SAMPLED_POSES, Pair, pair_names, pose_collision, survey_contacts
from armd.collision.model import CollisionModel
from armd.spec import ArmSpec, Shape

STAND_IN_CONTACT = f"in contact in every one of {SAMPLED_POSES} sampled poses because of the mesh stand-ins"


@dataclass(frozen=True)
class ContactReview:
    """Pairs allowed for the stand-ins, pairs of the URDF's own shapes always in contact, how the rest collides."""

    allowed: tuple[Pair, ...] = ()
    kept: tuple[Pair, ...] = ()
    rest: str | None = None

    @property
    def allow_comment(self) -> str:
        """Why the allowed pairs are allowed, for the YAML beside ``collision.allow``."""
        return f"{STAND_IN_CONTACT}: allowed by the import, review them with the shapes"

    def warnings(self) -> list[str]:
        """One sentence for each thing the user must look at: the allowed pairs, the kept ones, the rest pose."""
        found = []
        if self.allowed:
            found.append(f"allowed {pair_names(self.allowed)} (collision.allow): {STAND_IN_CONTACT}; review them")
        if self.kept:
            found.append(
                f"{pair_names(self.kept)}: the URDF's own shapes are in contact in every one of {SAMPLED_POSES} "
                "sampled poses, so every IK answer and motion is refused: fix the shapes, or allow the pair"
            )
        if self.rest is not None:
            found.append(
                f"the rest pose (every joint at 0, clipped into its limits) collides: {self.rest}; "
                "choose a collision-free rest pose (`armd check` refuses this one)"
            )
        return found


def review_contacts(spec: ArmSpec, real: dict[str, tuple[Shape, ...]]) -> tuple[ArmSpec, ContactReview]:
    """The spec with the stand-ins' always-touching pairs allowed, and the review; ``real``: the URDF's own shapes."""
    if not spec.collision.shapes:
        return spec, ContactReview()
    model = CollisionModel(spec)
    always = survey_contacts(model).always
    kept: tuple[Pair, ...] = ()
    if always:
        own = dataclasses.replace(
            spec,
            collision=dataclasses.replace(spec.collision, shapes=real),
            workspace=dataclasses.replace(spec.workspace, z_min=model.z_min),
        )
        kept = tuple(pair for pair in survey_contacts(CollisionModel(own)).always if pair in always)
    allowed = tuple(pair for pair in always if pair not in kept)
    if allowed:
        collision = dataclasses.replace(spec.collision, allow=(*spec.collision.allow, *allowed))
        spec = dataclasses.replace(spec, collision=collision)
        model = CollisionModel(spec)
    return spec, ContactReview(allowed, kept, pose_collision(model, spec.rest))

