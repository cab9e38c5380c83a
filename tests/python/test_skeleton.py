import json

import numpy as np
import pytest

import mvmocap as mm


def test_kinect_v2_names_parents_and_index(model):
    assert model.num_joints == 25 and len(model) == 25
    assert model.joint_names[0] == "SpineBase" and model.joint_names[24] == "ThumbRight"
    assert model.parents.dtype == np.int64 and model.parents[0] == -1
    assert model.parents[model.index("KneeRight")] == model.index("HipRight")
    assert model.index("HIP_RIGHT") == model.index("HipRight") == 16
    with pytest.raises(ValueError, match="unknown joint 'Tail'"):
        model.index("Tail")


def test_azure_kinect_is_built_in():
    azure = mm.azure_kinect()
    assert azure.num_joints == 32
    assert azure.joint_names[azure.root] == "PELVIS"
    assert "knee_right_flexion" in azure.angle_names


def test_a_model_is_data(tmp_path):
    """A third tracker's joint set loads from JSON and fuses without any code change."""
    doc = {
        "format": "mvmocap-skeleton", "version": 1, "name": "three_link",
        "joints": [{"name": "root", "parent": None}, {"name": "mid", "parent": "root"},
                   {"name": "tip", "parent": "mid"}],
        "angles": [{"name": "bend", "joint": "mid", "kind": "hinge", "joints": ["root", "mid", "tip"],
                    "range_deg": [0, 90]}],
    }
    path = tmp_path / "three_link.json"
    path.write_text(json.dumps(doc))
    m = mm.SkeletonModel.load(str(path))
    assert m.joint_names == ["root", "mid", "tip"] and list(m.parents) == [-1, 0, 1]
    profile = mm.BodyProfile(m, [np.nan, 1.0, 1.0])
    out = mm.Fuser(m, profile, "physical").fuse(np.zeros((2, 3, 3)) + [[[0, 0, 0], [1, 0, 0], [1, 1, 0]]],
                                                np.full((2, 3), 2))
    np.testing.assert_allclose(out.positions, [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    assert mm.SkeletonModel.from_json(m.to_json()).angle_names == ["bend"]


def test_bad_model_files(tmp_path):
    with pytest.raises(OSError, match="cannot open"):
        mm.SkeletonModel.load(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "mvmocap-skeleton", "version": 1, "name": "x", "joints": [{"name": "a", "parent": "b"}]}')
    with pytest.raises(OSError, match="unknown joint \"b\""):
        mm.SkeletonModel.load(str(bad))
    with pytest.raises(ValueError, match="unknown built-in"):
        mm.SkeletonModel.builtin("kinect_v3")
