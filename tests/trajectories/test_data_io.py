import numpy as np
import pytest

from cocarry.errors import CocarryError, DataFormatError
from cocarry.trajectories import (
    Trajectory,
    read_csv,
    read_thesis_recording,
    read_trajectory,
    thesis_trajectory,
    write_thesis_recording,
)
from cocarry.trajectories.trajectory import THESIS_COLUMNS


def full_trajectory(n=50):
    rng = np.random.default_rng(3)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return Trajectory(
        t=np.arange(n) * 0.002, position=rng.normal(size=(n, 3)),
        velocity=rng.normal(size=(n, 3)), acceleration=rng.normal(size=(n, 3)),
        force=rng.normal(size=(n, 3)), orientation=q, torque=rng.normal(size=(n, 3)),
        joints=rng.normal(size=(n, 6)), extras={"tank": rng.normal(size=n)},
    )


def test_csv_round_trip_is_exact(tmp_path):
    traj = full_trajectory()
    path = traj.to_csv(tmp_path / "a.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:13] == "t,x,y,z,vx,vy,vz,ax,ay,az,fx,fy,fz".split(",")
    assert header[13:] == ["qw", "qx", "qy", "qz", "tx", "ty", "tz",
                           "q1", "q2", "q3", "q4", "q5", "q6", "tank"]
    back = read_csv(path)
    for name in ("t", "position", "velocity", "acceleration", "force", "orientation", "torque",
                 "joints"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    np.testing.assert_array_equal(back.extras["tank"], traj.extras["tank"])


def test_minimal_csv_and_thesis_csv_columns(tmp_path):
    traj = thesis_trajectory("mjt1", mass=2.0)
    path = traj.to_csv(tmp_path / "m.csv")
    assert path.read_text().splitlines()[0] == "t,x,y,z,vx,vy,vz,ax,ay,az,fx,fy,fz"
    back = read_csv(path)
    np.testing.assert_allclose(back.force, 2.0 * back.acceleration)
    p = tmp_path / "min.csv"
    p.write_text("t,x,y,z\n0,0,0,0\n0.1,1,0,0\n0.2,2,0,0\n")
    tr = read_csv(p).with_derivatives()
    np.testing.assert_allclose(tr.velocity[:, 0], 10.0)


@pytest.mark.parametrize(
    "content, match",
    [
        ("", "empty"),
        ("t,x,y,z\n", "no data"),
        ("x,y,z\n0,0,0\n", "missing column 't'"),
        ("t,x,y\n0,0,0\n", "position"),
        ("t,x,y,z,fx,fy\n0,0,0,0,0,0\n", "incomplete force"),
        ("t,x,y,z\n0,0,0,0\n0.1,nan,0,0\n", "non-finite"),
        ("t,x,y,z\n0,0,0,0\n0.1,abc,0,0\n", "non-numeric"),
        ("t,x,y,z\n0,0,0,0\n0.1,0,0\n", "fields"),
        ("t,x,y,z\n0,0,0,0\n0,1,0,0\n", "strictly increasing"),
    ],
)
def test_malformed_csv_is_rejected(tmp_path, content, match):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    with pytest.raises(DataFormatError, match=match):
        read_csv(p)


def test_trajectory_validates_shapes_and_quaternions():
    with pytest.raises(CocarryError, match="position"):
        Trajectory(t=[0, 1], position=np.zeros((3, 3)))
    with pytest.raises(CocarryError, match="unit norm"):
        Trajectory(t=[0, 1], position=np.zeros((2, 3)), orientation=np.ones((2, 4)))
    with pytest.raises(CocarryError, match="non-finite"):
        Trajectory(t=[0, 1], position=[[0, 0, 0], [np.inf, 0, 0]])


def _write_thesis_file(path, pos, rotvec, f_tcp, joints):
    data = np.hstack([pos, rotvec, f_tcp, joints])
    np.savetxt(path, data, delimiter=", ", header=", ".join(THESIS_COLUMNS), comments="")


def test_thesis_reader_converts_force_from_tcp_to_base_frame(tmp_path):
    from scipy.spatial.transform import Rotation

    n = 20
    rng = np.random.default_rng(0)
    rotvec = np.tile([0.0, 0.0, np.pi / 2], (n, 1))  # TCP rotated 90° about base z
    f_tcp = np.tile([1.0, 0.0, 0.0], (n, 1))  # along TCP x = base y
    p = tmp_path / "rec.csv"
    _write_thesis_file(p, rng.normal(size=(n, 3)), rotvec, f_tcp, rng.normal(size=(n, 6)))
    tr = read_thesis_recording(p, rate=50)
    np.testing.assert_allclose(tr.force, np.tile([0.0, 1.0, 0.0], (n, 1)), atol=1e-12)
    np.testing.assert_allclose(tr.extras["fx_tcp"], 1.0)
    np.testing.assert_allclose(tr.t[1], 1 / 50)
    q = tr.orientation[0]  # [w, x, y, z] of 90° about z
    np.testing.assert_allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)
    # general rotations: f_base = R f_tcp, and writing back gives the TCP-frame force again
    rotvec = Rotation.random(n, random_state=1).as_rotvec()
    f_tcp = rng.normal(size=(n, 3))
    _write_thesis_file(p, rng.normal(size=(n, 3)), rotvec, f_tcp, rng.normal(size=(n, 6)))
    tr = read_thesis_recording(p, rate=50)
    np.testing.assert_allclose(tr.force, Rotation.from_rotvec(rotvec).apply(f_tcp), atol=1e-12)
    out = write_thesis_recording(tr, tmp_path / "back.csv")
    again = read_thesis_recording(out, rate=50)
    np.testing.assert_allclose(again.force, tr.force, atol=1e-9)
    np.testing.assert_allclose(again.extras["fx_tcp"], f_tcp[:, 0], atol=1e-9)


def test_thesis_reader_needs_rate_and_right_columns(tmp_path):
    p = tmp_path / "rec.csv"
    _write_thesis_file(p, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 6)))
    with pytest.raises(CocarryError, match="rate"):
        read_trajectory(p, "auto")
    with pytest.raises(CocarryError, match="rate"):
        read_thesis_recording(p, rate=-1)
    assert read_trajectory(p, "auto", rate=100).meta["format"] == "thesis"
    bad = tmp_path / "bad.csv"
    bad.write_text("pos_x, pos_y\n0, 0\n")
    with pytest.raises(DataFormatError, match="not a thesis recording"):
        read_thesis_recording(bad, rate=50)


def test_real_recordings_base_frame_force_correlates_with_velocity(physical_recordings):
    # The recorder stored force in the TCP frame; in the base frame it must follow the hand
    # velocity (hand guiding), which the raw TCP-frame force does not on every axis.
    for path in physical_recordings:
        tr = read_thesis_recording(path, rate=50).with_derivatives()
        f_tcp = np.column_stack([tr.extras[k] for k in ("fx_tcp", "fy_tcp", "fz_tcp")])
        moving = [i for i in range(3) if np.ptp(tr.position[:, i]) > 0.1]
        c_base = [np.corrcoef(tr.force[:, i], tr.velocity[:, i])[0, 1] for i in moving]
        c_tcp = [np.corrcoef(f_tcp[:, i], tr.velocity[:, i])[0, 1] for i in moving]
        assert min(c_base) > 0.6
        assert min(c_tcp) < 0.4
