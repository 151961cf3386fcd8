"""Human-like motion: minimum-jerk trajectories, forces, training sets and recorded data."""

from .forces import (
    MEASURED_UR10E_NOISE,
    SensorNoise,
    force_from_acceleration,
    measure_sensor_noise,
    measure_sensor_noise_pooled,
    rest_segments,
)
from .minjerk import MinimumJerkTrajectory, SampledMotion, flash_hogan, sample_times
from .presets import PRESETS, preset, preset_names
from .trajectory import (
    Trajectory,
    read_csv,
    read_thesis_recording,
    read_trajectory,
    write_thesis_recording,
)

__all__ = [
    "MEASURED_UR10E_NOISE",
    "PRESETS",
    "MinimumJerkTrajectory",
    "SampledMotion",
    "SensorNoise",
    "Trajectory",
    "flash_hogan",
    "force_from_acceleration",
    "measure_sensor_noise",
    "measure_sensor_noise_pooled",
    "preset",
    "preset_names",
    "read_csv",
    "read_thesis_recording",
    "read_trajectory",
    "rest_segments",
    "sample_times",
    "write_thesis_recording",
]


def thesis_trajectory(name: str, mass: float = 1.0, rate: float = 500.0) -> Trajectory:
    """A thesis preset (``'mjt1'`` … ``'mjt4'``) sampled at ``rate`` Hz with ``force = mass·a``."""
    motion = preset(name).sample(rate)
    return Trajectory.from_motion(motion, mass=mass, meta={"source": name, "mass_kg": mass})


__all__.append("thesis_trajectory")

from .dataset import Dataset, generate_dataset, load_dataset  # noqa: E402
from .recorded import RecordedPath, load_recorded_path  # noqa: E402

__all__ += ["Dataset", "RecordedPath", "generate_dataset", "load_dataset", "load_recorded_path"]
