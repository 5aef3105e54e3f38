"""Force-informed targets: x_f = x_o + k_f f (DexForce, Eq. 2)."""

from __future__ import annotations

import numpy as np

from dexforce_core.constants import K_F_DEFAULT
from dexforce_core.errors import ConfigError
from dexforce_core.validate import finite_float

K_F_RANGE = (0.0, 0.05)


def check_k_f(k_f: object) -> float:
    """`k_f` as a float in [0, 0.05] m/N, else ConfigError."""
    return finite_float("k_f (m/N)", k_f, lo=K_F_RANGE[0], hi=K_F_RANGE[1])


def force_informed_targets(x_o: np.ndarray, f: np.ndarray, k_f: float = K_F_DEFAULT) -> np.ndarray:
    """Targets that make an impedance controller reproduce the demonstrated forces.

    Args:
        x_o: observed fingertip positions, m, world; shape (T, n_fingers, 3) or (n_fingers, 3).
        f: force each fingertip exerts on the environment, N, world; same shape as x_o.
        k_f: stiffness parameter, m/N, in [0, 0.05].

    Returns:
        x_f = x_o + k_f * f, same shape, float64. With k_f = 0 it is x_o.
    """
    k_f = check_k_f(k_f)
    x_o = np.asarray(x_o, dtype=np.float64)
    f = np.asarray(f, dtype=np.float64)
    if x_o.shape != f.shape or x_o.ndim not in (2, 3) or x_o.shape[-1] != 3:
        raise ConfigError(
            f"x_o and f must both have shape (T, n_fingers, 3) or (n_fingers, 3); "
            f"got {x_o.shape} and {f.shape}"
        )
    if not (np.all(np.isfinite(x_o)) and np.all(np.isfinite(f))):
        raise ConfigError("x_o and f must be finite; found NaN or Inf")
    return x_o + k_f * f
