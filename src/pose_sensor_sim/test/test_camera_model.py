"""Camera model: field of view, exact poses without noise, noise statistics, seeding."""

import numpy as np
import pytest

from pose_sensor_sim.camera import CameraModel, TruePart, observe


def _parts(n, rng):
    return [TruePart(k + 1, 'block', np.array([rng.uniform(0.0, 0.8), rng.uniform(-0.3, 0.3),
                                                0.01]), np.eye(3)) for k in range(n)]


def test_without_noise_detections_equal_truth_inside_the_field_of_view():
    camera = CameraModel()
    parts = _parts(50, np.random.default_rng(0))
    seen = observe(camera, parts, np.random.default_rng(1))
    inside = [p for p in parts if camera.in_view(p.position)]
    assert [o.instance_id for o in seen] == sorted(p.instance_id for p in inside)
    for observation in seen:
        truth = next(p for p in parts if p.instance_id == observation.instance_id)
        np.testing.assert_array_equal(observation.position, truth.position)
        np.testing.assert_array_equal(observation.rotation, truth.rotation)


def test_noise_statistics_match_the_parameters():
    camera = CameraModel(position_sigma=0.002, yaw_sigma=0.01, tilt_sigma=0.02,
                         miss_probability=0.2)
    part = TruePart(1, 'block', np.array([0.4, 0.0, 0.01]), np.eye(3))
    rng = np.random.default_rng(5)
    frames = [observe(camera, [part], rng) for _ in range(4000)]
    seen = [f[0] for f in frames if f]
    assert len(seen) / len(frames) == pytest.approx(0.8, abs=0.02)
    dx = np.array([o.position[0] - 0.4 for o in seen])
    assert dx.std() == pytest.approx(0.002, rel=0.05)
    tilt = np.array([np.arccos(np.clip(o.rotation[2, 2], -1, 1)) for o in seen])
    # |tilt| of a zero-mean gaussian: rms equals sigma.
    assert np.sqrt((tilt ** 2).mean()) == pytest.approx(0.02, rel=0.05)


def test_same_seed_same_frames():
    camera = CameraModel(position_sigma=0.001, miss_probability=0.3)
    parts = _parts(20, np.random.default_rng(2))
    first = observe(camera, parts, np.random.default_rng(9))
    second = observe(camera, parts, np.random.default_rng(9))
    assert [(o.instance_id, o.position.tolist()) for o in first] == \
        [(o.instance_id, o.position.tolist()) for o in second]


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match='field of view'):
        CameraModel(x_min=1.0, x_max=0.0)
    with pytest.raises(ValueError, match='miss_probability'):
        CameraModel(miss_probability=1.5)
