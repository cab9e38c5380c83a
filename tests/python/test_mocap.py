"""BVH reading, forward kinematics and the CMU -> Kinect v2 mapping."""

from pathlib import Path

import numpy as np
import pytest

from mvmocap.sim import mocap

from conftest import needs

TWO_JOINTS = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Knee
  {
    OFFSET 0 -2 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 0 0 0
0 0 0 90 0 0 0 0 90
"""


def test_forward_kinematics_by_hand(tmp_path):
    path = tmp_path / "two.bvh"
    path.write_text(TWO_JOINTS)
    b = mocap.read_bvh(path)
    assert b.names == ["Hips", "Knee", "Knee_End"] and b.parents.tolist() == [-1, 0, 1]
    p = b.positions()
    np.testing.assert_allclose(p[0], [[1, 2, 3], [1, 0, 3], [1, -1, 3]], atol=1e-12)
    # Frame 1: the root turned 90 degrees about Z (x -> y), the knee 90 about X.
    # Knee at R_z(90) (0,-2,0) = (2, 0, 0); its end at that + R_z(90) R_x(90) (0,-1,0) = (2, 0, -1).
    np.testing.assert_allclose(p[1], [[0, 0, 0], [2, 0, 0], [2, 0, -1]], atol=1e-12)


def test_bad_bvh_files_are_named(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text(TWO_JOINTS.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"))
    with pytest.raises(ValueError, match=r"bad.bvh:\d+: unknown channel"):
        mocap.read_bvh(bad)
    bad.write_text(TWO_JOINTS.replace("1 2 3 0 0 0 0 0 0", "1 2 3"))
    with pytest.raises(ValueError, match="MOTION"):
        mocap.read_bvh(bad)
    bad.write_text("hello")
    with pytest.raises(ValueError, match="not a BVH"):
        mocap.read_bvh(bad)


@pytest.mark.parametrize("clip", ["cmu_131_01", "cmu_131_03"])
def test_cmu_clips_map_onto_kinect_joints(clip, model):
    b = mocap.read_bvh(mocap.bundled_clip(clip))
    assert b.frames > 900 and abs(b.frame_time - 1 / 120) < 1e-5
    kinect = mocap.cmu_to_kinect(b)
    world = b.positions(mocap.CMU_TO_METRES)
    assert kinect.shape == (b.frames, 25, 3) and np.isfinite(kinect).all()
    # Each mapped joint is its source joint's position, exactly.
    for name, sources in mocap.CMU_KINECT_MAP.items():
        expected = np.mean([world[:, b.index(s)] for s in sources], axis=0)
        np.testing.assert_allclose(kinect[:, model.index(name)], expected)
    # An adult's proportions: legs, arms, the head above the shoulders, hips apart.
    def bone(a, c):
        return np.median(np.linalg.norm(kinect[:, model.index(c)] - kinect[:, model.index(a)], axis=-1))
    assert 0.35 < bone("HipRight", "KneeRight") < 0.5 and 0.35 < bone("KneeLeft", "AnkleLeft") < 0.5
    assert 0.2 < bone("ShoulderLeft", "ElbowLeft") < 0.35
    head, neck = kinect[:, model.index("Head"), 1], kinect[:, model.index("SpineShoulder"), 1]
    assert np.all(head > neck)
    hips = kinect[:, model.index("HipLeft")] - kinect[:, model.index("HipRight")]
    assert np.median(np.linalg.norm(hips, axis=-1)) > 0.1


SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "mocap"


@needs((SHARED / "qualisys_fullbody.c3d").is_file(),
       "needs ../shared/data/mocap/qualisys_fullbody.c3d (GPL test file, not shipped)")
def test_c3d_markers_give_ground_truth_joints(model):
    markers = mocap.read_c3d(SHARED / "qualisys_fullbody.c3d")
    assert markers.rate == 200.0 and markers.points.shape == (340, 55, 3) and len(markers.labels) == 55
    joints = mocap.joints_from_markers(markers, mocap.QUALISYS_KINECT_MAP, model)
    head, pelvis, ankle = (joints[:, model.index(j)] for j in ("Head", "SpineBase", "AnkleLeft"))
    # Y up and metres: the head above the pelvis above the ankles, a person's heights.
    assert np.nanmedian(head[:, 1] - pelvis[:, 1]) > 0.5 and np.nanmedian(pelvis[:, 1] - ankle[:, 1]) > 0.6
    shin = np.linalg.norm(joints[:, model.index("AnkleLeft")] - joints[:, model.index("KneeLeft")], axis=-1)
    assert 0.3 < np.nanmedian(shin) < 0.5
    assert np.isnan(joints[:, model.index("Neck")]).all()  # unmapped: not evaluated
    with pytest.raises(ValueError, match="does not have"):
        mocap.joints_from_markers(markers, {"Head": ["NOSE"]}, model)
