"""Joint laws run at the control rate: fixed PD, variable impedance (eq. 2, 3), a nonlinear law."""

from hiercontrol.joint_laws.cubic_spring import CubicSpring
from hiercontrol.joint_laws.fixed_pd import FixedPD
from hiercontrol.joint_laws.pd_family import PDFamilyLaw, select
from hiercontrol.joint_laws.variable_impedance import (
    ImpedanceScaling,
    VariableImpedance,
    scale_action,
)

LAWS = {"fixed-pd": FixedPD, "variable-impedance": VariableImpedance, "cubic-spring": CubicSpring}


def make_law(name: str, torque_limits, **kwargs):
    """Build a law by its CLI name; unknown names list the available ones."""
    if name not in LAWS:
        raise ValueError(f"unknown law {name!r}; available: {', '.join(LAWS)}")
    return LAWS[name](torque_limits, **kwargs)


__all__ = [
    "LAWS",
    "CubicSpring",
    "FixedPD",
    "ImpedanceScaling",
    "PDFamilyLaw",
    "VariableImpedance",
    "make_law",
    "scale_action",
    "select",
]
