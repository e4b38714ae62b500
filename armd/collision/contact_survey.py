"""Which checked pairs of an arm touch in every, and in none, of a fixed, counted sample of its joint space.

``armd check`` prints the survey (pairs always in contact are candidates for ``collision.allow``)
and the URDF import allows the always-touching pairs that only its mesh stand-ins keep in contact
(``armd.description.urdf_contacts``). Both draw the same seeded sample, so a pair the import
allowed is one ``armd check`` would have called always in contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armd.collision.model import CollisionModel
from armd.spec import ArmSpec

SAMPLED_POSES = 4096  # the fixed, seeded set of joint configurations the survey samples
SAMPLE_SEED = 12

Pair = tuple[str, str]


def sampled_poses(spec: ArmSpec) -> np.ndarray:
    """SAMPLED_POSES configurations drawn uniformly within the joint limits, the same every run."""
    rng = np.random.default_rng(SAMPLE_SEED)
    return rng.uniform(spec.lower, spec.upper, (SAMPLED_POSES, spec.dof))


def pair_names(pairs: tuple[Pair, ...]) -> str:
    """``a–b, c–d`` or ``none``."""
    return ", ".join(f"{a}–{b}" for a, b in pairs) or "none"


@dataclass(frozen=True)
class ContactSurvey:
    """The checked pairs in contact (closer than the margin) in every sampled pose, and in none."""

    always: tuple[Pair, ...]
    never: tuple[Pair, ...]


def survey_contacts(model: CollisionModel) -> ContactSurvey:
    """The survey of ``model``'s checked pairs over ``sampled_poses`` of its arm."""
    touching = model.distances(sampled_poses(model.spec), cutoff=model.margin) < model.margin
    columns = list(zip(model.pairs, touching.T, strict=True))
    return ContactSurvey(
        always=tuple(pair for pair, column in columns if column.all()),
        never=tuple(pair for pair, column in columns if not column.any()),
    )


def pose_collision(model: CollisionModel, q: tuple[float, ...]) -> str | None:
    """``a with b (x mm inside the m mm margin)`` for the closest pair when ``q`` collides, else None."""
    clearance = model.clearance(np.array([q]))
    if clearance.value[0] >= 0.0:
        return None
    a, b = model.pairs[int(clearance.pair[0])]
    return f"{a} with {b} ({-clearance.value[0] * 1000:.1f} mm inside the {model.margin * 1000:g} mm margin)"
