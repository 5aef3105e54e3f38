"""Cartesian impedance control and force-informed targets."""

from dexforce_core.control.impedance import (
    K_P_DEFAULT,
    K_V_DEFAULT,
    ImpedanceCfg,
    ImpedanceController,
)
from dexforce_core.control.targets import K_F_DEFAULT, K_F_RANGE, check_k_f, force_informed_targets

__all__ = [
    "K_F_DEFAULT",
    "K_F_RANGE",
    "K_P_DEFAULT",
    "K_V_DEFAULT",
    "ImpedanceCfg",
    "ImpedanceController",
    "check_k_f",
    "force_informed_targets",
]
