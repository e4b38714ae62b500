"""The URDF fixtures of tests/urdf/ and the chains the tests take from them, and ikpy as the reference FK."""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

URDF_DIR = Path(__file__).parent / "urdf"
URDF_TEXTS = Path(__file__).parent / "urdf_texts"
"""Small made-up URDF texts that unit tests read (and edit), apart from the real arms of URDF_DIR."""


@dataclass(frozen=True)
class UrdfChain:
    """One chain of a URDF file: the file, its base and tip links, and how many moving joints lie between."""

    file: str
    base: str
    tip: str
    dof: int
    directory: Path = URDF_DIR

    @property
    def path(self) -> Path:
        return self.directory / self.file

    def __str__(self) -> str:
        return f"{self.file}:{self.base}-{self.tip}"


OPEN_MANIPULATOR_X = UrdfChain("open_manipulator_x.urdf", "world", "end_effector_link", 4)
PANDA = UrdfChain("panda.urdf", "panda_link0", "panda_hand_tcp", 7)
UR5 = UrdfChain("ur5.urdf", "base_link", "tool0", 6)
REAL_ARMS = (OPEN_MANIPULATOR_X, PANDA, UR5)
CHAINS = (
    *REAL_ARMS,
    UrdfChain("ur5.urdf", "world", "ee_link", 6),
    UrdfChain("panda.urdf", "panda_link0", "panda_link7", 7),
    UrdfChain("panda.urdf", "panda_link2", "panda_link8", 5),
    UrdfChain("open_manipulator_x.urdf", "link2", "link5", 3),
    UrdfChain("mixed_chain.urdf", "world", "tcp", 4),
    UrdfChain("mixed_chain.urdf", "a_bracket", "camera", 2),
)


def element_path(chain: UrdfChain) -> list[str]:
    """Link, joint, link, ... names from base to tip, found with ElementTree (independently of armd)."""
    root = ET.parse(chain.path).getroot()
    parent_joint = {j.find("child").attrib["link"]: j for j in root.findall("joint")}
    names = [chain.tip]
    while names[-1] != chain.base:
        joint = parent_joint[names[-1]]
        names += [joint.attrib["name"], joint.find("parent").attrib["link"]]
    return names[::-1]


class IkpyReference:
    """ikpy's FK of the same chain: an independent implementation to compare armd against."""

    def __init__(self, chain: UrdfChain) -> None:
        from ikpy.chain import Chain

        path = element_path(chain)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.chain = Chain.from_urdf_file(str(chain.path), base_elements=path, symbolic=False, name=str(chain))
        # ikpy's links: its origin link, then one per joint of the path; past the tip it may go on
        # down the first child of each link, so the tip is the frame after the path's last joint.
        self.tip_index = len(path) // 2
        self.moving = np.array([link.joint_type != "fixed" for link in self.chain.links])
        self.moving[self.tip_index + 1 :] = False

    def fk(self, q: np.ndarray) -> np.ndarray:
        """The tip pose (4, 4) for armd's joint vector q (moving joints only)."""
        full = np.zeros(len(self.chain.links))
        full[self.moving] = q
        return self.chain.forward_kinematics(full, full_kinematics=True)[self.tip_index]
