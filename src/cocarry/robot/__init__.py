"""The UR10e: MuJoCo model, kinematics, dynamics and robot backends (see docs/architecture.md)."""
