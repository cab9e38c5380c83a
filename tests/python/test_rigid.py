import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mvmocap as mm

from conftest import random_rotation


def rotation_error_deg(a, b):
    return np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1)))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(3, 60))
def test_recovers_random_rigid_transforms(seed, count):
    rng = np.random.default_rng(seed)
    rot, trans = random_rotation(rng), rng.normal(size=3) * 2
    src = rng.uniform(-2, 2, size=(count, 3))
    T = mm.rigid_transform(src, src @ rot.T + trans)
    np.testing.assert_allclose(T.rotation, rot, atol=1e-8)
    np.testing.assert_allclose(T.translation, trans, atol=1e-8)
    assert T.rms < 1e-8 and T.num_inliers == count
    assert np.isclose(np.linalg.det(T.rotation), 1.0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_recovers_transforms_under_noise(seed):
    rng = np.random.default_rng(seed)
    rot, trans = random_rotation(rng), rng.normal(size=3)
    src = rng.uniform(-2, 2, size=(200, 3))
    dst = src @ rot.T + trans + rng.normal(0, 0.01, size=src.shape)
    T = mm.rigid_transform(src, dst)
    assert rotation_error_deg(T.rotation, rot) < 0.5
    assert np.linalg.norm(T.translation - trans) < 0.01
    assert 0.012 < T.rms < 0.022  # sqrt(3) x 1 cm, from the residuals


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), outlier_fraction=st.floats(0.0, 0.4))
def test_ransac_rejects_outliers(seed, outlier_fraction):
    rng = np.random.default_rng(seed)
    rot, trans = random_rotation(rng), rng.normal(size=3)
    src = rng.uniform(-2, 2, size=(50, 3))
    dst = src @ rot.T + trans + rng.normal(0, 0.002, size=src.shape)
    bad = rng.random(50) < outlier_fraction
    dst[bad] += rng.uniform(0.5, 3.0, size=(bad.sum(), 3)) * rng.choice([-1, 1], size=(bad.sum(), 3))
    T = mm.rigid_transform(src, dst, ransac=True, inlier_threshold=0.02, seed=seed)
    assert rotation_error_deg(T.rotation, rot) < 0.2
    assert np.linalg.norm(T.translation - trans) < 0.005
    np.testing.assert_array_equal(T.inliers, ~bad)
    # The same settings as an options object: every field reachable, the keywords overriding it.
    options = mm.RansacOptions(enabled=True, inlier_threshold=0.5, confidence=0.9999, seed=seed)
    again = mm.rigid_transform(src, dst, ransac=options, inlier_threshold=0.02)
    np.testing.assert_array_equal(again.inliers, T.inliers)


def test_ransac_options_are_checked_by_name():
    assert mm.RansacOptions().todict() == {"enabled": False, "inlier_threshold": 0.05, "max_iterations": 1000,
                                           "confidence": 0.999, "seed": 0}
    with pytest.raises(TypeError, match="threshold"):
        mm.rigid_transform(np.eye(3), np.eye(3), threshold=0.1)


def test_transform_api():
    rng = np.random.default_rng(0)
    rot, trans = random_rotation(rng), np.array([1.0, 2.0, 3.0])
    T = mm.Transform(rot, trans)
    M = T.matrix
    assert M.shape == (4, 4)
    np.testing.assert_allclose(mm.Transform(M).matrix, M)
    p = rng.normal(size=(5, 3))
    np.testing.assert_allclose(T.apply(p), p @ rot.T + trans)
    np.testing.assert_allclose(T.apply(p[0]), p[0] @ rot.T + trans)
    np.testing.assert_allclose(T.inverse().apply(T.apply(p)), p, atol=1e-12)
    np.testing.assert_allclose((T @ T.inverse()).matrix, np.eye(4), atol=1e-12)
    assert T.inliers is None and T.rms == 0.0
    with pytest.raises(ValueError, match="not a rotation"):
        mm.Transform(np.diag([2.0, 1, 1, 1]))


def test_weights():
    src = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    dst = src.copy()
    dst[3, 0] += 0.5
    T = mm.rigid_transform(src, dst, weights=[1, 1, 1, 0])
    np.testing.assert_allclose(T.matrix, np.eye(4), atol=1e-12)
    assert list(T.inliers) == [True, True, True, False]


@pytest.mark.parametrize("src, dst, weights, message", [
    (np.zeros((2, 3)), np.zeros((2, 3)), None, "at least 3"),
    (np.c_[np.arange(5.0), 2 * np.arange(5.0), np.zeros(5)], np.zeros((5, 3)), None, "collinear"),
    (np.eye(3), np.full((3, 3), np.nan), None, "dst contains NaN"),
    (np.eye(3), np.eye(4)[:, :3], None, "dst: has 4 points"),
    (np.eye(3)[:, :2], np.eye(3), None, r"src: expected shape \(M, 3\)"),
    (np.eye(3), np.eye(3), [1, -1, 1], "non-negative"),
    (np.array([["a", "b", "c"]] * 3), np.eye(3), None, "real numbers"),
])
def test_bad_input_is_a_value_error(src, dst, weights, message):
    with pytest.raises(ValueError, match=message):
        mm.rigid_transform(src, dst, weights)
