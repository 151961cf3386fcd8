"""cocarry — a human and a UR10e carrying an object together.

Sub-packages follow the data flow:

``trajectories``  human-like motion (minimum jerk), forces, data sets, recorded data
``human``         the simulated human arm (ground truth impedance and intention)
``intention``     motion-intention predictors (ARX, NARX network, sparse Bayesian, minimum jerk)
``impedance``     human impedance estimators (variable damping, IEFD, Bayesian, online)
``control``       admittance controller, energy tank, safety limits, joint PD
``robot``         UR10e model (MuJoCo), kinematics, robot backends (simulation, RTDE)
``system``        the full 500 Hz co-carrying loop, scenarios and metrics
``experiments``   reproductions of the thesis' tables and figures

Conventions: SI units, positions in metres, forces in newtons, sample time 0.002 s, quaternions
scalar-first ``[w, x, y, z]``, arrays shaped ``(n_samples, n_axes)``.
"""

__version__ = "0.1.0"

DEFAULT_DT = 0.002
"""Default sample time in seconds (500 Hz, the UR10e's RTDE rate)."""

DEFAULT_RATE = 500.0
"""Default sample rate in Hz."""

GRAVITY = 9.81
"""Standard gravity used throughout the project [m/s^2]."""
