import numpy as np
import pytest

from cocarry.errors import CocarryError, DataFormatError
from cocarry.trajectories import (
    SensorNoise,
    force_from_acceleration,
    generate_dataset,
    load_dataset,
    measure_sensor_noise,
    read_thesis_recording,
)


def test_dataset_follows_the_thesis_recipe_and_is_reproducible(tmp_path):
    ds = generate_dataset(200, seed=7)
    assert len(ds) == 200
    counts = np.array([len(w) for w in ds.waypoints])
    assert counts.min() == 2 and counts.max() == 5
    allwp = np.vstack(ds.waypoints)
    assert allwp.min() >= -0.5 and allwp.max() <= 0.5
    gaps = np.concatenate([np.diff(t) for t in ds.times])
    assert set(np.unique(gaps)) <= set(range(1, 8)) and gaps.min() == 1 and gaps.max() == 7
    assert all(t[0] == 0 for t in ds.times)
    tr = ds.trajectory(3)
    np.testing.assert_allclose(tr.position[[0, -1]], ds.waypoints[3][[0, -1]], atol=1e-12)
    np.testing.assert_allclose(tr.velocity[[0, -1]], 0, atol=1e-12)
    np.testing.assert_allclose(tr.acceleration[[0, -1]], 0, atol=1e-12)
    np.testing.assert_allclose(tr.force, 5.0 * tr.acceleration)
    again = generate_dataset(200, seed=7)
    np.testing.assert_array_equal(np.vstack(again.waypoints), allwp)
    other = generate_dataset(200, seed=8)
    assert not np.array_equal(np.vstack(other.waypoints)[:10], allwp[:10])
    path = ds.save(tmp_path / "d.npz")
    back = load_dataset(path)
    assert back.params == ds.params and back.params["seed"] == 7
    np.testing.assert_array_equal(back.trajectory(3).position, tr.position)
    arr = back.arrays()
    k = 3
    s = slice(arr["offsets"][k], arr["offsets"][k + 1])
    np.testing.assert_allclose(arr["position"][s], tr.position, atol=1e-6)


def test_dataset_rejects_bad_parameters_and_files(tmp_path):
    with pytest.raises(CocarryError, match="n:"):
        generate_dataset(0)
    with pytest.raises(CocarryError, match="waypoints"):
        generate_dataset(5, min_waypoints=1)
    with pytest.raises(CocarryError, match="mass"):
        generate_dataset(5, mass=-1)
    bad = tmp_path / "x.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(DataFormatError):
        load_dataset(bad)
    np.savez(tmp_path / "y.npz", a=np.zeros(3))
    with pytest.raises(DataFormatError, match="not a cocarry dataset"):
        load_dataset(tmp_path / "y.npz")


def test_force_is_mass_times_acceleration():
    a = np.random.default_rng(0).normal(size=(10, 3))
    np.testing.assert_allclose(force_from_acceleration(a, 5.0), 5 * a)
    with pytest.raises(CocarryError, match="mass"):
        force_from_acceleration(a, 0.0)
    with pytest.raises(CocarryError, match="non-finite"):
        force_from_acceleration(np.full((3, 3), np.nan))


def test_sensor_noise_has_the_requested_level_correlation_and_is_seeded():
    noise = SensorNoise(std=(0.35, 0.22, 0.2), bias=(1.0, 0.0, -2.0), ar=0.5, seed=4)
    e = noise.sample(200_000)
    np.testing.assert_allclose(e.mean(axis=0), [1.0, 0.0, -2.0], atol=0.01)
    np.testing.assert_allclose(e.std(axis=0), [0.35, 0.22, 0.2], rtol=0.03)
    x = e - e.mean(axis=0)
    lag1 = np.sum(x[1:] * x[:-1], axis=0) / np.sum(x * x, axis=0)
    np.testing.assert_allclose(lag1, 0.5, atol=0.02)
    np.testing.assert_array_equal(SensorNoise(seed=1).sample(10), SensorNoise(seed=1).sample(10))
    drift = SensorNoise(std=(0, 0, 0), drift_std=0.1, seed=0).sample(50_000, dt=0.002)
    # random walk: increments have standard deviation drift_std * sqrt(dt)
    np.testing.assert_allclose(np.diff(drift, axis=0).std(axis=0), 0.1 * np.sqrt(0.002),
                               rtol=0.03)
    with pytest.raises(CocarryError, match="ar"):
        SensorNoise(ar=1.5)
    with pytest.raises(CocarryError, match="std"):
        SensorNoise(std=(-1, 0, 0))


def test_measure_sensor_noise_recovers_a_known_level():
    n = 1000
    pos = np.zeros((n, 3))
    pos[300:700, 0] = np.linspace(0, 0.5, 400)  # moving in the middle
    f = SensorNoise(std=(0.3, 0.2, 0.1), ar=0.0, seed=2).sample(n)
    f[300:700] += 10.0
    m = measure_sensor_noise(f, pos)
    np.testing.assert_allclose(m["std"], [0.3, 0.2, 0.1], rtol=0.1)
    assert len(m["segments"]) == 2


def test_measured_noise_of_the_real_recordings(physical_recordings):
    for path in physical_recordings:
        tr = read_thesis_recording(path, rate=50)
        f_tcp = np.column_stack([tr.extras[k] for k in ("fx_tcp", "fy_tcp", "fz_tcp")])
        m = measure_sensor_noise(f_tcp, tr.position)
        assert np.all((m["std"] > 0.1) & (m["std"] < 0.5))
        assert np.all(np.abs(m["bias"]) < 3.5)


def test_pooled_noise_weights_recordings_by_their_samples():
    from cocarry.trajectories import measure_sensor_noise_pooled

    still = np.zeros((2000, 3))
    a = SensorNoise(std=(0.1, 0.1, 0.1), ar=0.0, seed=1).sample(2000)
    b = SensorNoise(std=(0.3, 0.3, 0.3), ar=0.0, seed=2).sample(2000)
    m = measure_sensor_noise_pooled([(a, still), (b, still)])
    np.testing.assert_allclose(m["std"], np.sqrt((0.1**2 + 0.3**2) / 2), rtol=0.05)
    assert m["n_samples"] == 4000 and [s[0] for s in m["segments"]] == [0, 1]
