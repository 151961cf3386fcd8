"""Random minimum-jerk training sets (thesis §3.2, "NARX Network").

Each trajectory has 2–5 waypoints (uniform), each coordinate uniform in ``[-0.5, 0.5]`` m, the
first waypoint at t = 0 and integer time gaps of 1–7 s (uniform), zero velocity and acceleration
at both ends. The thesis trained on 1000 such 3-D trajectories ("3000 trajectories", one per
axis) with force = 5 kg × acceleration.

The set is saved as one small ``.npz`` file that describes itself: the generation parameters
(JSON in ``params``), every trajectory's waypoints and times and its piecewise-quintic coefficients
(``coefficients``, per segment ``c_0..c_5`` of ``x(t) = sum_k c_k ((t - t_i) / h_i)^k``). The
samples are exact functions of those, so they are recomputed on load rather than stored (1000
trajectories at 500 Hz would be 5 million samples, ~230 MB compressed); ``with_samples=True``
stores them too, in float32, for tools outside this package. :func:`load_dataset` reads it back;
:meth:`Dataset.trajectory` gives one trajectory as a :class:`~cocarry.trajectories.Trajectory`
and :meth:`Dataset.arrays` all samples concatenated.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import DEFAULT_RATE
from .._validation import positive
from ..errors import CocarryError, DataFormatError
from .minjerk import MinimumJerkTrajectory, sample_times
from .trajectory import Trajectory

__all__ = ["Dataset", "generate_dataset", "load_dataset"]

FORMAT_VERSION = 1


@dataclass
class Dataset:
    """A set of random minimum-jerk trajectories with their generation parameters.

    ``waypoints`` is a list of ``(n_k, n_dims)`` arrays and ``times`` a list of ``(n_k,)`` arrays;
    ``params`` holds the generation parameters (``rate_hz``, ``mass_kg``, ``seed`` …).
    """

    params: dict
    waypoints: list[np.ndarray]
    times: list[np.ndarray]
    progress: bool = field(default=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.waypoints) != len(self.times):
            raise CocarryError("waypoints and times: need one entry per trajectory")
        pairs = zip(self.waypoints, self.times, strict=True)
        if self.progress:
            from tqdm import tqdm

            pairs = tqdm(pairs, total=len(self.times), desc="trajectories", unit="traj")
        self._trajs = [MinimumJerkTrajectory(w, t) for w, t in pairs]

    def __len__(self) -> int:
        return len(self.waypoints)

    @property
    def rate(self) -> float:
        return float(self.params["rate_hz"])

    @property
    def mass(self) -> float:
        return float(self.params["mass_kg"])

    def lengths(self) -> np.ndarray:
        """Number of samples of every trajectory."""
        return np.array([len(sample_times(t[0], t[-1], self.rate)) for t in self.times])

    @property
    def n_samples(self) -> int:
        return int(self.lengths().sum())

    def generator(self, k: int) -> MinimumJerkTrajectory:
        """The minimum-jerk trajectory object of trajectory ``k``."""
        if not 0 <= k < len(self):
            raise CocarryError(f"trajectory index {k} out of range 0..{len(self) - 1}")
        return self._trajs[k]

    def trajectory(self, k: int) -> Trajectory:
        """Trajectory ``k`` sampled at the set's rate, with force = mass · acceleration."""
        motion = self.generator(k).sample(self.rate)
        return Trajectory.from_motion(motion, mass=self.mass,
                                      meta={"source": "dataset", "index": k, **self.params})

    def __iter__(self):
        return (self.trajectory(k) for k in range(len(self)))

    def arrays(self, dtype=np.float32, progress: bool = False) -> dict[str, np.ndarray]:
        """All trajectories sampled and concatenated: ``t``, ``position``, ``velocity``,
        ``acceleration``, ``force`` and ``offsets`` (trajectory ``k`` is rows
        ``offsets[k]:offsets[k+1]``). Never build regressors across an offset boundary."""
        lengths = self.lengths()
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        total, n_dims = int(offsets[-1]), self.waypoints[0].shape[1]
        out = {k: np.empty((total, n_dims), dtype=dtype)
               for k in ("position", "velocity", "acceleration")}
        t_all = np.empty(total, dtype=dtype)
        iterator = range(len(self))
        if progress:
            from tqdm import tqdm

            iterator = tqdm(iterator, desc="sampling", unit="traj")
        for k in iterator:
            tk = sample_times(self.times[k][0], self.times[k][-1], self.rate)
            s = slice(offsets[k], offsets[k + 1])
            out["position"][s], out["velocity"][s], out["acceleration"][s] = (
                self._trajs[k].evaluate_many(tk, (0, 1, 2)))
            t_all[s] = tk
        out["force"] = (self.mass * out["acceleration"]).astype(dtype)
        out["t"] = t_all
        out["offsets"] = offsets
        return out

    def save(self, path: str | Path, with_samples: bool = False) -> Path:
        """Write the set as ``.npz`` (see module docstring)."""
        p = Path(path)
        if p.suffix != ".npz":
            raise CocarryError(f"dataset file must end in .npz, got {p.name!r}")
        payload = dict(
            params=np.array(json.dumps(self.params)),
            format_version=np.array(FORMAT_VERSION),
            n_waypoints=np.array([len(w) for w in self.waypoints]),
            waypoints=np.vstack(self.waypoints),
            times=np.concatenate(self.times),
            coefficients=np.concatenate([tr.coefficients for tr in self._trajs]),
        )
        if with_samples:
            payload.update(self.arrays())
        from ..outputs import save_npz

        return save_npz(p, compressed=False, **payload)


def generate_dataset(
    n: int = 1000,
    seed: int = 0,
    *,
    rate: float = DEFAULT_RATE,
    mass: float = 5.0,
    min_waypoints: int = 2,
    max_waypoints: int = 5,
    coord_range: tuple[float, float] = (-0.5, 0.5),
    min_gap: int = 1,
    max_gap: int = 7,
    n_dims: int = 3,
    progress: bool = False,
) -> Dataset:
    """Generate ``n`` random minimum-jerk trajectories (thesis §3.2), reproducibly from ``seed``.

    Defaults follow the thesis: 2–5 waypoints, coordinates U[-0.5, 0.5] m, integer gaps of
    1–7 s, zero boundary velocity/acceleration, force = 5 kg × acceleration, 500 Hz. All random
    numbers are drawn at once (vectorised); ``progress`` shows a progress bar while the
    trajectories are solved.
    """
    if int(n) != n or n < 1:
        raise CocarryError(f"n: must be a positive integer, got {n}")
    if not (2 <= min_waypoints <= max_waypoints):
        raise CocarryError(f"waypoints: need 2 <= min_waypoints <= max_waypoints, got "
                           f"{min_waypoints}, {max_waypoints}")
    if not (1 <= min_gap <= max_gap):
        raise CocarryError(f"gaps: need 1 <= min_gap <= max_gap, got {min_gap}, {max_gap}")
    lo, hi = (float(v) for v in coord_range)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise CocarryError(f"coord_range: need finite low < high, got {coord_range}")
    if int(n_dims) != n_dims or n_dims < 1:
        raise CocarryError(f"n_dims: must be a positive integer, got {n_dims}")
    rate = positive(rate, "rate")
    mass = positive(mass, "mass")
    n = int(n)
    rng = np.random.default_rng(seed)
    counts = rng.integers(min_waypoints, max_waypoints + 1, size=n)
    coords = rng.uniform(lo, hi, size=(n, max_waypoints, n_dims))
    gaps = rng.integers(min_gap, max_gap + 1, size=(n, max_waypoints - 1))
    t_all = np.concatenate([np.zeros((n, 1)), np.cumsum(gaps, axis=1)], axis=1).astype(float)
    waypoints = [coords[k, :c] for k, c in enumerate(counts)]
    times = [t_all[k, :c] for k, c in enumerate(counts)]
    params = {
        "generator": "cocarry.trajectories.dataset.generate_dataset",
        "n": n, "seed": seed, "rate_hz": rate, "mass_kg": mass,
        "min_waypoints": min_waypoints, "max_waypoints": max_waypoints,
        "coord_range_m": [lo, hi], "min_gap_s": min_gap, "max_gap_s": max_gap,
        "n_dims": int(n_dims), "boundary_velocity": 0.0, "boundary_acceleration": 0.0,
        "force": "mass * acceleration",
    }  # fmt: skip
    return Dataset(params=params, waypoints=waypoints, times=times, progress=progress)


def load_dataset(path: str | Path) -> Dataset:
    """Read a set written by :meth:`Dataset.save` / ``cocarry dataset``."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such file: {p}")
    try:
        z = np.load(p, allow_pickle=False)
        files = set(z.files)
    except Exception as exc:  # numpy raises several types for a corrupt file
        raise DataFormatError(f"{p}: not a readable .npz file ({exc})") from None
    need = {"params", "n_waypoints", "waypoints", "times"}
    missing = sorted(need - files)
    if missing:
        raise DataFormatError(f"{p}: not a cocarry dataset (missing {missing})")
    counts = z["n_waypoints"]
    split = np.cumsum(counts)[:-1]
    try:
        params = json.loads(str(z["params"]))
        return Dataset(params=params, waypoints=list(np.split(z["waypoints"], split)),
                       times=list(np.split(z["times"], split)))
    except (ValueError, KeyError) as exc:
        raise DataFormatError(f"{p}: malformed dataset ({exc})") from None
