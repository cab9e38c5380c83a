"""mvmocap: multi-view motion capture with physically plausible fusion.

Several depth sensors (Kinect v2 class) see the same people; their skeletons are brought into one
world frame and fused joint by joint, each sensor's estimate weighted by its tracking state, how
far its bone lengths are from the person's pre-measured ones and whether its joint angles stay in
the person's range of motion. Arrays are float64 metres: positions (K, N, 3) for K sensors and N
joints, tracking states (K, N) with 0 NotTracked, 1 Inferred, 2 Tracked.
"""

try:
    from ._core import (
        FUSED_SENSOR_ID,
        BodyProfile,
        CalibrationError,
        ConfidenceOptions,
        DEPTH_RANGE_M,
        DepthCamera,
        Engine,
        Frame,
        FusionResult,
        Fuser,
        FuserOptions,
        IcpOptions,
        IcpResult,
        MeasureOptions,
        RansacOptions,
        RecordingWriter,
        Rig,
        SensorStats,
        SkeletonCalibrationOptions,
        ServerSettings,
        ServerStats,
        SkeletonModel,
        TrackingState,
        Transform,
        __version__,
        azure_kinect,
        bodies_at_instants,
        calibrate_from_skeletons,
        confidence_terms,
        decode_frame,
        depth_to_points,
        encode_frame,
        find_floor,
        floor_aligned_world,
        generate_key,
        icp,
        intrinsics_from_fov,
        joint_angles,
        joint_mapping,
        kinect_v2,
        list_devices,
        median_depth,
        method_needs_profile,
        methods,
        optimize_pose_graph,
        read_key_file,
        read_point_cloud,
        rigid_transform,
        server_options,
        voxel_downsample,
        write_key_file,
        write_point_cloud,
    )
except ImportError as exc:  # pragma: no cover - only when the package was not built
    raise ImportError(
        "mvmocap's compiled core (mvmocap._core) could not be imported: "
        f"{exc}. Install the package with `pip install .` from the source tree "
        "(see README.md), which builds it."
    ) from exc

import sys as _sys

from .io.recording import Recording, read_recording
from .net import SensorClient, Server
from .sim import depth as depthsim
from .workflows.calibrate import RigResult, calibrate_rig

# `import mvmocap.depthsim` as well as `mvmocap.depthsim`: the depth simulator lives in sim/ with the
# other simulators.
_sys.modules[f"{__name__}.depthsim"] = depthsim


def __getattr__(name):  # mm.batch, imported when first used (it brings pandas and Dask along)
    if name == "batch":
        import importlib

        return importlib.import_module(".workflows.batch", __name__)
    raise AttributeError(f"module 'mvmocap' has no attribute {name!r}")

__all__ = [
    "FUSED_SENSOR_ID",
    "BodyProfile",
    "CalibrationError",
    "ConfidenceOptions",
    "DEPTH_RANGE_M",
    "DepthCamera",
    "Engine",
    "Frame",
    "FusionResult",
    "Fuser",
    "FuserOptions",
    "IcpOptions",
    "IcpResult",
    "MeasureOptions",
    "RansacOptions",
    "Recording",
    "RecordingWriter",
    "Rig",
    "RigResult",
    "SensorClient",
    "SensorStats",
    "SkeletonCalibrationOptions",
    "Server",
    "ServerSettings",
    "ServerStats",
    "SkeletonModel",
    "TrackingState",
    "Transform",
    "__version__",
    "azure_kinect",
    "bodies_at_instants",
    "calibrate_from_skeletons",
    "calibrate_rig",
    "depthsim",
    "confidence_terms",
    "decode_frame",
    "depth_to_points",
    "encode_frame",
    "find_floor",
    "floor_aligned_world",
    "generate_key",
    "icp",
    "intrinsics_from_fov",
    "joint_angles",
    "joint_mapping",
    "kinect_v2",
    "list_devices",
    "median_depth",
    "method_needs_profile",
    "methods",
    "optimize_pose_graph",
    "read_key_file",
    "read_point_cloud",
    "read_recording",
    "rigid_transform",
    "server_options",
    "voxel_downsample",
    "write_key_file",
    "write_point_cloud",
]
