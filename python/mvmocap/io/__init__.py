"""Readers and writers of the files mvmocap meets, one module a format: `tracks` (the
`SkeletonTrack` every skeleton reader returns, and what is done with tracks), `ntu` (NTU RGB+D
``.skeleton``), `skeleton_csv` (a CSV layout of our own), `azure_json` (Azure Kinect Body Tracking
JSON), `recording` (the server's recordings), `export` (fused motion as CSV, TRC, C3D, BVH),
`depth_images` and `point_pairs` (the inputs of a calibration from clouds)."""

from .azure_json import read_azure_kinect_json
from .ntu import NtuName, parse_name, read_ntu_skeleton, write_ntu_skeleton
from .recording import Recording, read_recording
from .skeleton_csv import read_skeleton_csv, write_skeleton_csv
from .tracks import SkeletonTrack, in_model, model_of_joints, nearest_frames, single_body, timeline

__all__ = ["SkeletonTrack", "model_of_joints", "in_model", "nearest_frames", "timeline", "single_body", "NtuName",
           "parse_name", "read_ntu_skeleton", "write_ntu_skeleton", "read_skeleton_csv", "write_skeleton_csv",
           "read_azure_kinect_json", "Recording", "read_recording"]
