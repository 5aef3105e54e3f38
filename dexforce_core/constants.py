"""The method's and the simulation's fixed numbers, each defined once.

Light on purpose (no MuJoCo, no torch): the recording metadata's defaults, the
controller, the task environment and the learning code all read them from here.
"""

from __future__ import annotations

FRAME_HZ = 30.0
"""Recording rate of demonstrations, replays and rollouts (the paper's 30 Hz)."""

PHYSICS_TIMESTEP_S = 1.0 / 480.0
"""Physics step of the hand scene: 16 steps per 30 Hz frame."""

K_F_DEFAULT = 0.0045
"""m/N: the paper's force-informed target gain, for every task."""

K_P_DEFAULT = 310.0
"""N/m: the Cartesian impedance stiffness of the paper's controller."""

K_V_DEFAULT = 2.0
"""N s/m: its damping."""

CONTACT_THRESHOLD_N = 0.55
"""|f| above which a fingertip counts as in contact (the paper's binary-contact signal)."""

RECOMMEND_K_F_STEP = 0.0005
"""m/N: the k_f step `dexforce recommend` sweeps with by default (5x the paper's 0.0001,
so ten demos of a task take minutes rather than an hour)."""
