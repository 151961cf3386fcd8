"""The project's one trajectory type and its CSV formats.

:class:`Trajectory` holds time and position and, optionally, velocity, acceleration, orientation
(quaternion ``[w, x, y, z]``), force, torque and joint angles, all sampled at the same instants
and all in the **base frame** unless a name says otherwise. Extra signals (e.g. the raw TCP-frame
force of a thesis recording) live in ``extras`` under their column names.

Project CSV
    Header row, comma separated, columns in this order when present:
    ``t,x,y,z,vx,vy,vz,ax,ay,az,fx,fy,fz,qw,qx,qy,qz,tx,ty,tz,q1..q6`` followed by any extra
    columns. ``t,x,y,z`` are required. See :meth:`Trajectory.to_csv` / :func:`read_csv`.

Thesis recorder CSV (``physical_traj_*.csv``)
    See :func:`read_thesis_recording`.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._validation import as_array, positive
from ..errors import CocarryError, DataFormatError

__all__ = [
    "COLUMNS",
    "THESIS_COLUMNS",
    "Trajectory",
    "read_csv",
    "read_thesis_recording",
    "read_trajectory",
    "write_thesis_recording",
]

# (attribute, column names) in the canonical order of the project CSV.
COLUMNS: list[tuple[str, tuple[str, ...]]] = [
    ("position", ("x", "y", "z")),
    ("velocity", ("vx", "vy", "vz")),
    ("acceleration", ("ax", "ay", "az")),
    ("force", ("fx", "fy", "fz")),
    ("orientation", ("qw", "qx", "qy", "qz")),
    ("torque", ("tx", "ty", "tz")),
    ("joints", ("q1", "q2", "q3", "q4", "q5", "q6")),
]
_SIGNALS = [name for name, _ in COLUMNS]

THESIS_COLUMNS = [
    "pos_x", "pos_y", "pos_z", "ori_x", "ori_y", "ori_z", "f_x", "f_y", "f_z",
    "q_base", "q_shoulder", "q_elbow", "q_wrist1", "q_wrist2", "q_wrist3",
]  # fmt: skip
"""Header of the thesis recorder's CSV files."""


@dataclass
class Trajectory:
    """Time series of a motion, sampled at instants ``t`` (seconds, strictly increasing).

    Attributes
    ----------
    t: ``(n,)`` [s]
    position: ``(n, 3)`` [m], base frame
    velocity, acceleration: ``(n, 3)`` [m/s], [m/s²] or ``None``
    force: ``(n, 3)`` [N] — force applied by the human, base frame — or ``None``
    orientation: ``(n, 4)`` unit quaternions ``[w, x, y, z]`` of the TCP in the base frame, or None
    torque: ``(n, 3)`` [N·m], base frame, or ``None``
    joints: ``(n, 6)`` [rad] or ``None``
    extras: further named ``(n,)`` signals
    meta: free-form description (source, frames, sample rate assumptions, ...)
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    force: np.ndarray | None = None
    orientation: np.ndarray | None = None
    torque: np.ndarray | None = None
    joints: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.t = as_array(self.t, "t", ndim=1)
        n = self.t.shape[0]
        if n < 1:
            raise CocarryError("t: a trajectory needs at least one sample")
        if n > 1 and np.any(np.diff(self.t) <= 0):
            i = int(np.argmax(np.diff(self.t) <= 0))
            raise CocarryError(f"t: must be strictly increasing (t[{i}]={self.t[i]}, "
                               f"t[{i + 1}]={self.t[i + 1]})")
        for name, cols in COLUMNS:
            val = getattr(self, name)
            if val is None:
                continue
            arr = as_array(val, name)
            if arr.shape != (n, len(cols)):
                raise CocarryError(f"{name}: expected shape ({n}, {len(cols)}), got {arr.shape}")
            setattr(self, name, arr)
        if self.orientation is not None:
            norms = np.linalg.norm(self.orientation, axis=1)
            if np.any(np.abs(norms - 1.0) > 1e-6):
                raise CocarryError("orientation: quaternions must have unit norm")
        clean = {}
        for key, val in self.extras.items():
            arr = as_array(val, f"extras[{key!r}]", finite=False)
            if arr.shape != (n,):
                raise CocarryError(f"extras[{key!r}]: expected shape ({n},), got {arr.shape}")
            clean[str(key)] = arr
        self.extras = clean

    # ------------------------------------------------------------------ basics
    @property
    def n_samples(self) -> int:
        return self.t.shape[0]

    def __len__(self) -> int:
        return self.n_samples

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def dt(self) -> float:
        """Median sample time [s]."""
        if self.n_samples < 2:
            raise CocarryError("dt: a single-sample trajectory has no sample time")
        return float(np.median(np.diff(self.t)))

    @property
    def rate(self) -> float:
        """Median sample rate [Hz]."""
        return 1.0 / self.dt

    def present(self) -> list[str]:
        """Names of the optional signals that are present."""
        return [name for name in _SIGNALS if getattr(self, name) is not None]

    def __getitem__(self, index) -> Trajectory:
        """Slice in time: ``traj[100:200]``."""
        if not isinstance(index, slice):
            raise TypeError("Trajectory indices must be slices")
        kw = {name: (None if getattr(self, name) is None else getattr(self, name)[index])
              for name in _SIGNALS}
        return Trajectory(t=self.t[index], extras={k: v[index] for k, v in self.extras.items()},
                          meta=dict(self.meta), **kw)

    def copy(self, **changes) -> Trajectory:
        """A copy with some fields replaced."""
        return replace(self, **changes)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_motion(cls, motion, mass: float | None = 1.0, meta: dict | None = None):
        """Build from a :class:`~cocarry.trajectories.minjerk.SampledMotion`.

        ``force = mass * acceleration`` (thesis eq. 3.8) unless ``mass`` is ``None``.
        """
        force = None
        if mass is not None:
            from .forces import force_from_acceleration

            force = force_from_acceleration(motion.acceleration, mass)
        return cls(t=motion.t, position=motion.position, velocity=motion.velocity,
                   acceleration=motion.acceleration, force=force, meta=dict(meta or {}))

    def with_derivatives(self, overwrite: bool = False) -> Trajectory:
        """Fill in velocity and acceleration by central differences (``numpy.gradient``,
        second-order accurate, non-uniform ``t`` allowed) where they are missing."""
        if self.n_samples < 3:
            raise CocarryError("need at least 3 samples to differentiate")
        vel = self.velocity
        if vel is None or overwrite:
            vel = np.gradient(self.position, self.t, axis=0, edge_order=2)
        acc = self.acceleration
        if acc is None or overwrite:
            acc = np.gradient(vel, self.t, axis=0, edge_order=2)
        return self.copy(velocity=vel, acceleration=acc)

    # ------------------------------------------------------------------ CSV
    def columns(self) -> list[str]:
        """Column names this trajectory writes to a project CSV, in order."""
        cols = ["t"]
        for name, names in COLUMNS:
            if getattr(self, name) is not None:
                cols.extend(names)
        cols.extend(self.extras)
        return cols

    def to_array(self) -> np.ndarray:
        """All columns (see :meth:`columns`) as one ``(n, n_columns)`` array."""
        parts = [self.t[:, None]]
        for name, _ in COLUMNS:
            val = getattr(self, name)
            if val is not None:
                parts.append(val)
        parts.extend(v[:, None] for v in self.extras.values())
        return np.hstack(parts)

    def to_csv(self, path: str | Path) -> Path:
        """Write the project CSV (header row; columns as in :meth:`columns`)."""
        from ..outputs import save_csv

        return save_csv(path, self.to_array(), self.columns(), fmt="%.17g")


def _read_table(path: str | Path) -> tuple[list[str], np.ndarray]:
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such file: {p}")
    if p.is_dir():
        raise IsADirectoryError(f"expected a CSV file, got a directory: {p}")
    lineno = 1
    # utf-8-sig: a byte-order mark (Excel, Windows editors) is not part of the first column's name
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            try:
                header = [h.strip() for h in next(reader)]
            except StopIteration:
                raise DataFormatError(f"{p}: empty file") from None
            rows = []
            for lineno, row in enumerate(reader, start=2):
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) != len(header):
                    raise DataFormatError(
                        f"{p}: line {lineno} has {len(row)} fields, header has {len(header)}"
                    )
                try:
                    rows.append([float(c) for c in row])
                except ValueError:
                    raise DataFormatError(f"{p}: line {lineno} contains a non-numeric "
                                          "value") from None
    except UnicodeDecodeError as exc:
        raise DataFormatError(f"{p}: not a UTF-8 text file (byte {exc.start} of a line near "
                              f"line {lineno})") from None
    except csv.Error as exc:
        raise DataFormatError(f"{p}: line {lineno + 1}: not a CSV line ({exc})") from None
    if not rows:
        raise DataFormatError(f"{p}: no data rows")
    if len(set(header)) != len(header):
        raise DataFormatError(f"{p}: duplicate column names in header")
    return header, np.array(rows, dtype=float)


def read_csv(path: str | Path) -> Trajectory:
    """Read a project CSV (see module docstring). Requires ``t,x,y,z``; a signal group (e.g.
    ``fx,fy,fz``) must be complete or absent; unknown columns become ``extras``."""
    header, data = _read_table(path)
    idx = {name: i for i, name in enumerate(header)}
    if "t" not in idx:
        raise DataFormatError(f"{path}: missing column 't' (is this a thesis recording? use "
                              "--format thesis --rate HZ)")
    kw = {}
    used = {"t"}
    for name, names in COLUMNS:
        have = [c for c in names if c in idx]
        if not have:
            continue
        if len(have) != len(names):
            missing = [c for c in names if c not in idx]
            raise DataFormatError(f"{path}: incomplete {name} columns, missing {missing}")
        kw[name] = data[:, [idx[c] for c in names]]
        used.update(names)
    if "position" not in kw:
        raise DataFormatError(f"{path}: missing position columns x,y,z")
    cols = [c for c in header if c in used]
    finite = np.isfinite(data[:, [idx[c] for c in cols]])
    if not finite.all():
        r, c = np.argwhere(~finite)[0]
        raise DataFormatError(f"{path}: non-finite value in column {cols[c]!r}, data row {r + 1}")
    extras = {h: data[:, i] for h, i in idx.items() if h not in used}
    try:
        return Trajectory(t=data[:, idx["t"]], extras=extras, meta={"source": str(path)}, **kw)
    except CocarryError as exc:
        raise DataFormatError(f"{path}: {exc}") from None


def read_thesis_recording(path: str | Path, rate: float) -> Trajectory:
    """Read a thesis recorder file (``physical_traj_*.csv``) sampled at ``rate`` Hz.

    The recorder stored, per row, the TCP pose (position [m] in the base frame and orientation as
    a UR rotation vector [rad]), the wrench sensor's force **in the TCP frame** [N] and the six
    joint angles [rad], with no timestamps. We return

    * ``position`` — base frame, as recorded;
    * ``orientation`` — the rotation vector converted to a quaternion ``[w, x, y, z]``;
    * ``force`` — rotated into the **base frame**, ``f_base = R(rotvec) · f_tcp``, so that it is in
      the same frame as the position (the raw TCP-frame values are kept as ``extras`` ``fx_tcp,
      fy_tcp, fz_tcp``; the rotation vector as ``rx, ry, rz``);
    * ``t = k / rate`` — the sample rate is **not** in the file and must be given. 500 Hz (the
      recorder's aim) implies implausible hand speeds; see ``docs/data.md`` for our estimate.
    """
    rate = positive(rate, "rate")
    header, data = _read_table(path)
    if header != THESIS_COLUMNS:
        missing = [c for c in THESIS_COLUMNS if c not in header]
        raise DataFormatError(
            f"{path}: not a thesis recording (expected columns {', '.join(THESIS_COLUMNS)}"
            + (f"; missing {missing}" if missing else "; columns in a different order") + ")"
        )
    if not np.all(np.isfinite(data)):
        r, c = np.argwhere(~np.isfinite(data))[0]
        raise DataFormatError(f"{path}: non-finite value in column {header[c]!r}, data row "
                              f"{r + 1}")
    from scipy.spatial.transform import Rotation

    rotvec = data[:, 3:6]
    # a UR rotation vector's angle is in [0, pi]; a few turns are tolerated, beyond that the
    # value is not an orientation (and |r| overflows, which would surface as a bad force)
    angle = np.hypot(np.hypot(rotvec[:, 0], rotvec[:, 1]), rotvec[:, 2])
    if np.any(angle > 100.0):
        r = int(np.argmax(angle > 100.0))
        raise DataFormatError(f"{path}: rotation vector (columns {', '.join(header[3:6])}) in "
                              f"data row {r + 1} has an angle of {angle[r]:.3g} rad: not an "
                              "orientation (a UR rotation vector's angle is at most pi)")
    rot = Rotation.from_rotvec(rotvec)
    quat_xyzw = rot.as_quat()
    quat = np.column_stack([quat_xyzw[:, 3], quat_xyzw[:, :3]])
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    f_tcp = data[:, 6:9]
    f_base = rot.apply(f_tcp)
    extras = {"fx_tcp": f_tcp[:, 0], "fy_tcp": f_tcp[:, 1], "fz_tcp": f_tcp[:, 2],
              "rx": rotvec[:, 0], "ry": rotvec[:, 1], "rz": rotvec[:, 2]}
    meta = {
        "source": str(path),
        "format": "thesis",
        "rate_assumed_hz": rate,
        "force_frame": "base (converted from the recorder's TCP frame)",
    }
    return Trajectory(t=np.arange(len(data)) / rate, position=data[:, 0:3], force=f_base,
                      orientation=quat, joints=data[:, 9:15], extras=extras, meta=meta)


def write_thesis_recording(traj: Trajectory, path: str | Path) -> Path:
    """Write ``traj`` in the thesis recorder's format (force back in the TCP frame).

    Needs position, orientation, force (base frame) and joints.
    """
    missing = [n for n in ("orientation", "force", "joints") if getattr(traj, n) is None]
    if missing:
        raise CocarryError(f"thesis format needs {', '.join(missing)}")
    from scipy.spatial.transform import Rotation

    q = traj.orientation
    rot = Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]]))
    f_tcp = rot.inv().apply(traj.force)
    data = np.hstack([traj.position, rot.as_rotvec(), f_tcp, traj.joints])
    from ..outputs import save_csv

    return save_csv(path, data, THESIS_COLUMNS, fmt="%.17g", delimiter=", ")


def detect_format(path: str | Path) -> str:
    """``'thesis'`` if the file has the thesis recorder's header, else ``'project'``."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such file: {p}")
    if p.is_dir():
        raise IsADirectoryError(f"expected a CSV file, got a directory: {p}")
    try:
        with p.open(encoding="utf-8-sig", errors="replace") as fh:
            first = fh.readline(4096)
    except OSError as exc:
        raise DataFormatError(f"{p}: cannot be read ({exc.strerror})") from None
    return "thesis" if first.replace(" ", "").startswith("pos_x,") else "project"


def read_trajectory(path: str | Path, fmt: str = "auto", rate: float | None = None) -> Trajectory:
    """Read a trajectory file: ``fmt`` is ``'project'``, ``'thesis'`` or ``'auto'`` (by header).

    Thesis recordings need ``rate``.
    """
    if fmt not in ("auto", "project", "thesis"):
        raise CocarryError(f"format: expected auto, project or thesis, got {fmt!r}")
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt == "thesis":
        if rate is None:
            raise CocarryError(
                "thesis recordings have no timestamps: give the sample rate (--rate HZ)"
            )
        return read_thesis_recording(path, rate)
    traj = read_csv(path)
    if rate is not None and traj.n_samples > 1 and abs(traj.rate - rate) > 1e-6 * rate:
        raise CocarryError(f"--rate {rate} contradicts the file's timestamps ({traj.rate:.6g} Hz)")
    return traj

