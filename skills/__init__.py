"""Learning from demonstrations: preprocessing, GMM/GMR, the GMRDMP primitive, the registry.

>>> from skills import GMRDMP
>>> prim = GMRDMP(n_components=8, schedule="parabolic", kp=100.0, kd=20.0, random_state=0)
"""

from skills.exceptions import SkillError
from skills.gmm import GMMParameters, fit_gmm
from skills.gmr import GMR, PerComponentGMR
from skills.gmr_dmp import GMRDMP
from skills.registry import create_skill, get_or_train, register_skill, skill_types
from skills.skill import Skill, SkillStep

__all__ = [
    "GMR",
    "GMRDMP",
    "GMMParameters",
    "PerComponentGMR",
    "Skill",
    "SkillError",
    "SkillStep",
    "create_skill",
    "fit_gmm",
    "get_or_train",
    "register_skill",
    "skill_types",
]
