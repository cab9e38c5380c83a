"""
mvmocap's compiled core: skeleton models, rigid fits, body profiles, confidence and fusion.
"""
from __future__ import annotations
import collections.abc
import enum
import numpy
import numpy.typing
import os
import typing
import typing_extensions
__all__: list[str] = ['BodyProfile', 'CalibrationError', 'ConfidenceOptions', 'DEPTH_RANGE_M', 'DepthCamera', 'Engine', 'EngineOutput', 'FUSED_SENSOR_ID', 'Frame', 'FusedOutput', 'Fuser', 'FuserOptions', 'FusionResult', 'IcpOptions', 'IcpResult', 'MAX_DATAGRAM', 'MeasureOptions', 'MvmocapIOError', 'RansacOptions', 'RecordedFrame', 'RecordingContents', 'RecordingWriter', 'Rig', 'SensorStats', 'ServerOption', 'ServerSettings', 'ServerStats', 'SkeletonCalibrationOptions', 'SkeletonModel', 'TrackingState', 'Transform', 'azure_kinect', 'bodies_at_instants', 'calibrate_from_skeletons', 'confidence_terms', 'decode_frame', 'depth_to_points', 'encode_frame', 'find_floor', 'floor_aligned_world', 'generate_key', 'icp', 'intrinsics_from_fov', 'joint_angles', 'joint_mapping', 'kinect_v2', 'list_devices', 'median_depth', 'method_needs_profile', 'methods', 'optimize_pose_graph', 'read_key_file', 'read_point_cloud', 'rigid_transform', 'server_options', 'voxel_downsample', 'write_key_file', 'write_point_cloud']
class MvmocapIOError(OSError):
    pass
class TrackingState(enum.IntEnum):
    """
    Per-joint tracking state, with the Kinect v2 SDK's values.
    """
    INFERRED: typing.ClassVar[TrackingState]
    NOT_TRACKED: typing.ClassVar[TrackingState]
    TRACKED: typing.ClassVar[TrackingState]
    @classmethod
    def __new__(cls, value):
        ...
    def __format__(self, format_spec):
        ...
class SkeletonModel:
    """
    A joint set: names, the parent tree, body frames and joint angles (see docs/method.md).
    
    Built-ins: ``kinect_v2()`` (25 joints) and ``azure_kinect()`` (32 joints); others load from a
    JSON file with ``SkeletonModel.load(path)``.
    """
    @staticmethod
    def builtin(name: str) -> SkeletonModel:
        """
        A built-in model by name.
        """
    @staticmethod
    def builtin_names() -> list[str]:
        """
        The built-in models' names (the files of cpp/models/).
        """
    @staticmethod
    def from_json(text: str) -> SkeletonModel:
        """
        Parses a model from its JSON text.
        """
    @staticmethod
    def load(path: str) -> SkeletonModel:
        """
        Reads a model from a JSON file (OSError if it cannot).
        """
    @staticmethod
    def named(name_or_path: str) -> SkeletonModel:
        """
        A built-in model by name, else a model file by its path (OSError naming it).
        """
    def __len__(self) -> int:
        ...
    def __repr__(self) -> str:
        ...
    def angle_index(self, name: str) -> int:
        ...
    def index(self, name: str) -> int:
        """
        Index of a joint by name; case, '_' and '-' are ignored. ValueError when unknown.
        """
    def mirror_joints(self) -> list[int]:
        """
        Each joint's left/right counterpart's index (a joint on the midline: its own).
        """
    def to_json(self) -> str:
        ...
    @property
    def angle_joints(self) -> list[int]:
        """
        for each angle, the joint its range-of-motion term applies to
        """
    @property
    def angle_names(self) -> list[str]:
        ...
    @property
    def bones(self) -> list[tuple[int, int]]:
        """
        list of (parent, child) joint indices
        """
    @property
    def joint_names(self) -> list[str]:
        """
        list[str], in joint order
        """
    @property
    def name(self) -> str:
        ...
    @property
    def num_joints(self) -> int:
        ...
    @property
    def parents(self) -> numpy.typing.NDArray[numpy.int64]:
        """
        (N,) int64 array: the parent of each joint, -1 for the root
        """
    @property
    def root(self) -> int:
        ...
class Transform:
    """
    A proper rigid transform x' = R x + t (rotation, never a reflection), in metres.
    
    Named after the frames it maps, e.g. ``T_world_sensor`` maps sensor coordinates to world ones.
    ``Transform()`` is the identity; ``Transform(matrix)`` takes a 4x4 homogeneous matrix and
    ``Transform(rotation, translation)`` a (3,3) rotation and a (3,) translation.
    """
    @staticmethod
    def identity() -> Transform:
        ...
    @typing.overload
    def __init__(self) -> None:
        ...
    @typing.overload
    def __init__(self, matrix: typing.Any) -> None:
        ...
    @typing.overload
    def __init__(self, rotation: typing.Any, translation: typing.Any) -> None:
        ...
    def __matmul__(self, arg0: Transform) -> Transform:
        """
        (a @ b) applies b first, then a.
        """
    def __repr__(self) -> str:
        ...
    def apply(self, points: typing.Any) -> typing.Any:
        """
        Maps (P, 3) points (or one (3,) point); returns the same shape.
        """
    def inverse(self) -> Transform:
        ...
    @property
    def inliers(self) -> typing.Any:
        """
        (M,) bool array of the pairs used by the fit, or None if not fitted
        """
    @property
    def matrix(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 4]"]:
        """
        (4, 4) matrix
        """
    @property
    def num_inliers(self) -> typing.Any:
        ...
    @property
    def rms(self) -> float:
        """
        RMS residual of the fit that produced it (metres; 0 if not fitted)
        """
    @property
    def rotation(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]:
        """
        (3, 3) rotation matrix
        """
    @property
    def translation(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        (3,) translation, metres
        """
class RansacOptions:
    """
    rigid_transform()'s outlier rejection; the defaults are the C++ core's.
    
    enabled : reject outlier pairs by RANSAC before the fit.
    inlier_threshold : metres: a pair is an inlier when |R s + t - d| is at most this.
    max_iterations : minimal samples of 3 pairs, at most.
    confidence : stop early once an all-inlier sample has been drawn with this probability.
    seed : of the random samples.
    """
    __hash__: typing.ClassVar[None] = None
    __match_args__: typing.ClassVar[tuple] = ('enabled', 'inlier_threshold', 'max_iterations', 'confidence', 'seed')
    enabled: bool
    def __copy__(self) -> RansacOptions:
        ...
    def __deepcopy__(self, memo: dict) -> RansacOptions:
        ...
    def __eq__(self, other: typing.Any) -> typing.Any:
        ...
    def __init__(self, **kwargs) -> None:
        """
        Any field by name; the others keep the C++ defaults.
        """
    def __repr__(self) -> str:
        ...
    def todict(self) -> dict:
        """
        The fields as a dict (nested options as dicts, arrays as lists).
        """
    @property
    def confidence(self) -> float:
        ...
    @confidence.setter
    def confidence(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def inlier_threshold(self) -> float:
        ...
    @inlier_threshold.setter
    def inlier_threshold(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_iterations(self) -> int:
        ...
    @max_iterations.setter
    def max_iterations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def seed(self) -> int:
        ...
    @seed.setter
    def seed(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class MeasureOptions:
    """
    How a body profile is measured (BodyProfile.measure, BodyProfile.from_views); the defaults are the
    C++ core's.
    
    min_frames : frames in which both joints of a bone are Tracked, per bone.
    allow_partial : leave bones with too few frames unmeasured (NaN) instead of failing.
    still_speed_m_s : from_views: a sensor's frame counts as still when its Tracked joints moved less
        than this (median, m/s) since its previous frame, at frame_rate_hz.
    frame_rate_hz : from_views: the frames' rate.
    """
    __hash__: typing.ClassVar[None] = None
    __match_args__: typing.ClassVar[tuple] = ('min_frames', 'allow_partial', 'still_speed_m_s', 'frame_rate_hz')
    allow_partial: bool
    def __copy__(self) -> MeasureOptions:
        ...
    def __deepcopy__(self, memo: dict) -> MeasureOptions:
        ...
    def __eq__(self, other: typing.Any) -> typing.Any:
        ...
    def __init__(self, **kwargs) -> None:
        """
        Any field by name; the others keep the C++ defaults.
        """
    def __repr__(self) -> str:
        ...
    def todict(self) -> dict:
        """
        The fields as a dict (nested options as dicts, arrays as lists).
        """
    @property
    def frame_rate_hz(self) -> float:
        ...
    @frame_rate_hz.setter
    def frame_rate_hz(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def min_frames(self) -> int:
        ...
    @min_frames.setter
    def min_frames(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def still_speed_m_s(self) -> float:
        ...
    @still_speed_m_s.setter
    def still_speed_m_s(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class BodyProfile:
    """
    A person's pre-measured bone lengths and the range of motion of their joints.
    
    ``BodyProfile(model, bone_lengths=None)``: bone_lengths is an (N,) array in metres (the length of
    the bone from joint n's parent to joint n; the root's value is ignored; NaN = unknown). Ranges of
    motion start at the model's published defaults.
    """
    @staticmethod
    def from_json(text: str, model: SkeletonModel = None) -> BodyProfile:
        ...
    @staticmethod
    def from_views(positions: typing.Any, states: typing.Any, model: SkeletonModel, *, options: typing.Any = None, **kwargs) -> BodyProfile:
        """
        Measures bone lengths from F frames of K sensors' views of one person, from any take.
        
        positions: (F, K, N, 3) metres, each sensor in its own frame (bone lengths need no calibration);
        states: (F, K, N). Every sensor's frames are pooled. A bone is measured, as in ``measure``, over the
        frames in which the person stands still: a sensor's frame whose Tracked joints moved less than
        ``still_speed_m_s`` (median, at ``frame_rate_hz``) since its previous one. Where those are too few,
        it is measured over every frame. A bone still short of ``min_frames`` takes its left/right
        counterpart's length (its ``bone_frames`` 0). ValueError naming the bones left, unless
        ``allow_partial``. options: MeasureOptions (its defaults otherwise); **fields: any of its fields by
        name, overriding it.
        """
    @staticmethod
    def load(path: str, model: SkeletonModel = None) -> BodyProfile:
        """
        Reads a profile; its model is the built-in one named in the file unless given. OSError if unreadable.
        """
    @staticmethod
    def measure(positions: typing.Any, states: typing.Any, model: SkeletonModel, *, options: typing.Any = None, **kwargs) -> BodyProfile:
        """
        Measures bone lengths from F frames of one person standing in front of one sensor.
        
        positions: (F, N, 3) metres in the sensor's frame; states: (F, N). Each bone's length is the
        median over the frames in which both of its joints are Tracked; ``bone_spread`` is 1.4826 x the
        median absolute deviation and ``bone_frames`` the number of frames used. ValueError naming the
        bones with fewer than ``min_frames`` such frames (unless ``allow_partial``: those stay NaN).
        options: MeasureOptions (its defaults otherwise); **fields: any of its fields by name, overriding it.
        """
    def __init__(self, model: SkeletonModel, bone_lengths: typing.Any = None) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def save(self, path: str) -> None:
        """
        Writes the profile as JSON, atomically.
        """
    def set_angle_range(self, angle: str, min_deg: typing.SupportsFloat | typing.SupportsIndex, max_deg: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def set_bone_length(self, joint: str, length_m: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def to_json(self) -> str:
        ...
    @property
    def angle_ranges(self) -> dict:
        """
        {angle name: (min_deg, max_deg)}
        """
    @property
    def bone_frames(self) -> list[int]:
        """
        frames each bone was measured from
        """
    @property
    def bone_lengths(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        (N,) metres: bone from parent to joint n; NaN at the root and where unmeasured
        """
    @property
    def bone_spread(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        (N,) metres: robust spread of each measured bone
        """
    @property
    def model(self) -> SkeletonModel:
        ...
class ConfidenceOptions:
    """
    The confidence terms' settings (docs/method.md); the defaults are the C++ core's.
    
    state_weights : weights of NotTracked, Inferred, Tracked (the paper's 0, 0.3, 0.7).
    bone_kernel, bone_scale : g(|l_pre - l|) of the bone-length term: 'inverse', 'cauchy' or 'gaussian', metres.
    rom_kernel, rom_scale_below_deg, rom_scale_above_deg : the range-of-motion term past each bound, degrees.
    """
    __hash__: typing.ClassVar[None] = None
    __match_args__: typing.ClassVar[tuple] = ('state_weights', 'bone_kernel', 'bone_scale', 'rom_kernel', 'rom_scale_below_deg', 'rom_scale_above_deg')
    bone_kernel: str
    rom_kernel: str
    def __copy__(self) -> ConfidenceOptions:
        ...
    def __deepcopy__(self, memo: dict) -> ConfidenceOptions:
        ...
    def __eq__(self, other: typing.Any) -> typing.Any:
        ...
    def __init__(self, **kwargs) -> None:
        """
        Any field by name; the others keep the C++ defaults.
        """
    def __repr__(self) -> str:
        ...
    def todict(self) -> dict:
        """
        The fields as a dict (nested options as dicts, arrays as lists).
        """
    def validate(self) -> None:
        """
        ValueError naming a bad setting.
        """
    @property
    def bone_scale(self) -> float:
        ...
    @bone_scale.setter
    def bone_scale(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rom_scale_above_deg(self) -> float:
        ...
    @rom_scale_above_deg.setter
    def rom_scale_above_deg(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rom_scale_below_deg(self) -> float:
        ...
    @rom_scale_below_deg.setter
    def rom_scale_below_deg(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def state_weights(self) -> tuple[float, float, float]:
        ...
    @state_weights.setter
    def state_weights(self, arg1: typing.Any) -> None:
        ...
class FuserOptions:
    """
    A fuser's settings besides its method (docs/method.md); the defaults are the C++ core's.
    
    confidence : ConfidenceOptions.
    motion_scale : 'motion' only: metres per frame of the displacement kernel.
    sensor_positions : (K, 3) world-frame sensor positions; required by 'best_view'.
    outlier_distance : 'robust': with 3+ estimates of a joint, one that no other comes within this (m) of is rejected.
    filter_min_cutoff_hz, filter_beta, frame_rate_hz : 'robust': its causal One Euro filter.
    rigid : any method: every fused frame given the profile's bone lengths, the less confident joint of
        a bone moved the more (needs a profile).
    rigid_iterations : 'rigid': passes of the weighted projection before the exact one.
    """
    __hash__: typing.ClassVar[None] = None
    __match_args__: typing.ClassVar[tuple] = ('confidence', 'motion_scale', 'sensor_positions', 'outlier_distance', 'filter_min_cutoff_hz', 'filter_beta', 'frame_rate_hz', 'rigid', 'rigid_iterations')
    confidence: ConfidenceOptions
    rigid: bool
    sensor_positions: typing.Any
    def __copy__(self) -> FuserOptions:
        ...
    def __deepcopy__(self, memo: dict) -> FuserOptions:
        ...
    def __eq__(self, other: typing.Any) -> typing.Any:
        ...
    def __init__(self, **kwargs) -> None:
        """
        Any field by name; the others keep the C++ defaults.
        """
    def __repr__(self) -> str:
        ...
    def todict(self) -> dict:
        """
        The fields as a dict (nested options as dicts, arrays as lists).
        """
    @property
    def filter_beta(self) -> float:
        ...
    @filter_beta.setter
    def filter_beta(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def filter_min_cutoff_hz(self) -> float:
        ...
    @filter_min_cutoff_hz.setter
    def filter_min_cutoff_hz(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def frame_rate_hz(self) -> float:
        ...
    @frame_rate_hz.setter
    def frame_rate_hz(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def motion_scale(self) -> float:
        ...
    @motion_scale.setter
    def motion_scale(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def outlier_distance(self) -> float:
        ...
    @outlier_distance.setter
    def outlier_distance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rigid_iterations(self) -> int:
        ...
    @rigid_iterations.setter
    def rigid_iterations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class FusionResult:
    """
    Fused skeleton(s): positions, states and the weights used.
    """
    @property
    def confidence(self) -> typing.Any:
        """
        (N,) or (F, N): each fused joint's confidence, sum_k w_kn c_kn (0 where NotTracked); None when fuse_batch was not asked for it
        """
    @property
    def positions(self) -> typing.Any:
        """
        (N, 3) or (F, N, 3) world-frame metres; NaN where NotTracked
        """
    @property
    def states(self) -> typing.Any:
        """
        (N,) or (F, N) uint8 tracking states; None when fuse_batch was not asked for them
        """
    @property
    def weights(self) -> typing.Any:
        """
        (K, N) or (F, K, N): normalised per-sensor weights (each fused joint's sum is 1); None when fuse_batch was not asked for them
        """
class Fuser:
    """
    Fuses K sensors' skeletons (already in the world frame) joint by joint (paper eq. 2).
    
    Parameters
    ----------
    model : SkeletonModel
    profile : BodyProfile, optional; required by 'bone_length', 'physical' and 'robust'.
    method : 'average', 'state', 'bone_length', 'physical', 'best_view', 'motion' or 'robust'.
    options : FuserOptions, optional (its defaults otherwise).
    **settings : any field of FuserOptions or ConfidenceOptions by name, e.g. ``bone_scale=0.05``,
        ``sensor_positions=(K, 3)``, ``state_weights=(0, 0.3, 0.7)``; they override ``options``.
    """
    def __init__(self, model: SkeletonModel, profile: typing.Any = None, method: str = 'physical', *, options: typing.Any = None, **kwargs) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def fuse(self, positions: typing.Any, states: typing.Any, confidence: typing.Any = None) -> FusionResult:
        """
        Fuses one frame: positions (K, N, 3) world-frame metres, states (K, N); optional confidence (K, N)
        reported by the sensors, multiplied in. Returns a FusionResult with positions (N, 3), states (N,),
        weights (K, N) and confidence (N,). 'motion' remembers this frame for the next call.
        """
    def fuse_batch(self, positions: typing.Any, states: typing.Any, confidence: typing.Any = None, *, outputs: collections.abc.Sequence[str] = ['positions', 'states'], out: typing.Any = None) -> FusionResult:
        """
        Fuses F consecutive frames: positions (F, K, N, 3), states (F, K, N), optional confidence
        (F, K, N). Runs without the GIL.
        
        outputs : which results to compute: 'positions' (always), 'states' (F, N), 'weights' (F, K, N),
            'confidence' (F, N); default positions and states. The others are None in the result.
        out : a FusionResult of an earlier call whose arrays are written again instead of new ones
            (each output asked for must be there with the right shape and dtype). Returns a FusionResult
            holding those same arrays.
        """
    def reset(self) -> None:
        """
        Forgets the previous frame ('motion' is stateful).
        """
    @property
    def method(self) -> str:
        ...
    @property
    def model(self) -> SkeletonModel:
        ...
    @property
    def options(self) -> FuserOptions:
        """
        The FuserOptions it fuses with (a copy).
        """
    @property
    def profile(self) -> typing.Any:
        ...
class Frame:
    """
    One decoded skeleton frame: B bodies of N joints.
    """
    def __repr__(self) -> str:
        ...
    @property
    def age_us(self) -> int:
        """
        microseconds from capture to sending on the sender's clock (version 2; 0 from version 1)
        """
    @property
    def body_ids(self) -> numpy.typing.NDArray[numpy.uint64]:
        """
        (B,) uint64 tracking ids
        """
    @property
    def confidence(self) -> typing.Any:
        """
        (B, N) per-joint confidence, or None
        """
    @property
    def positions(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        (B, N, 3) metres; NaN where NotTracked
        """
    @property
    def sensor_id(self) -> int:
        """
        sender's sensor id (65535: a server's fused frame)
        """
    @property
    def sequence(self) -> int:
        ...
    @property
    def states(self) -> numpy.typing.NDArray[numpy.uint8]:
        """
        (B, N) uint8 tracking states
        """
    @property
    def tagged(self) -> bool:
        """
        it carried an authentication tag (checked only when decoded with a key)
        """
    @property
    def timestamp_us(self) -> int:
        """
        capture time, microseconds on the sender's clock
        """
    @property
    def version(self) -> int:
        """
        the datagram's protocol version (1 or 2)
        """
class RecordedFrame:
    """
    One record: a datagram decoded and when it was received.
    """
    @property
    def frame(self) -> Frame:
        ...
    @property
    def received_us(self) -> int:
        ...
class RecordingContents:
    """
    What read_recording found: whole records and what is past them.
    """
    @property
    def damage(self) -> str:
        ...
    @property
    def file_bytes(self) -> int:
        ...
    @property
    def frames(self) -> list[RecordedFrame]:
        ...
    @property
    def valid_bytes(self) -> int:
        ...
class RecordingWriter:
    """
    Appends datagrams to a recording (created if missing).
    """
    def __enter__(self) -> RecordingWriter:
        ...
    def __exit__(self, *args) -> None:
        ...
    def __init__(self, path: str) -> None:
        ...
    def append(self, datagram: bytes, received_us: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def close(self) -> None:
        ...
    def flush(self) -> None:
        ...
class Rig:
    """
    The sensors of a capture set-up and their poses: ``rig.poses[sensor_id]`` is T_world_sensor.
    ``world`` is "reference" (the reference sensor's camera space) or "floor" (Y up, origin on the floor).
    ``models`` names the skeleton model of sensors that send another model than the server's (a rig
    mixing Kinect v2 and Azure Kinect: their frames are mapped into the server's model by joint names).
    """
    @staticmethod
    def load(path: str) -> Rig:
        ...
    def __init__(self, poses: dict, world: str = 'reference', reference: typing.SupportsInt | typing.SupportsIndex = -1, sources: dict = {}, models: dict = {}, calibrations: dict = {}) -> None:
        ...
    def save(self, path: str) -> None:
        ...
    def to_json(self) -> str:
        ...
    @property
    def calibrations(self) -> dict:
        """
        {sensor id: how it was calibrated (a dict: method, fitness, ...)}
        """
    @property
    def models(self) -> dict[int, str]:
        """
        {sensor id: its skeleton model (a built-in name or a model file)}; a sensor without one sends the server's model
        """
    @property
    def poses(self) -> dict:
        """
        {sensor id: Transform T_world_sensor; its rms is the residual of the sensor's fit}
        """
    @property
    def reference(self) -> int:
        ...
    @property
    def sources(self) -> dict[int, str]:
        """
        {sensor id: the address its datagrams must come from}
        """
    @property
    def world(self) -> str:
        ...
class CalibrationError(RuntimeError):
    pass
class IcpResult:
    def __repr__(self) -> str:
        ...
    @property
    def T_target_source(self) -> Transform:
        """
        Transform mapping source onto target
        """
    @property
    def converged(self) -> bool:
        ...
    @property
    def fitness(self) -> float:
        """
        fraction of source points with a target point within the final distance
        """
    @property
    def information(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 6]"]:
        """
        (6, 6): the final matches' Gauss-Newton Hessian over a left perturbation of T_target_source [rotation rad, translation m] in the target's frame, divided by the residual variance
        """
    @property
    def iterations(self) -> int:
        ...
    @property
    def rmse(self) -> float:
        """
        RMS distance of those correspondences, metres
        """
    @property
    def source_points(self) -> int:
        ...
    @property
    def target_points(self) -> int:
        ...
class IcpOptions:
    """
    ICP's settings (icp()); the defaults are the C++ core's.
    
    method : 'point_to_plane' or 'point_to_point'.
    voxel_size : metres of the downsampling grid; 0: the clouds as they are.
    max_correspondence_distance : the coarsest level's, metres; it halves down to twice the voxel size.
    max_iterations : per level.
    transformation_epsilon : convergence: the squared change of the transform.
    min_fitness : refused below this fraction of matched source points.
    max_rmse : refused above this inlier RMSE, metres; 0: two thirds of the final distance.
    normal_neighbours : point-to-plane: the neighbours each normal is fitted to.
    """
    __hash__: typing.ClassVar[None] = None
    __match_args__: typing.ClassVar[tuple] = ('method', 'voxel_size', 'max_correspondence_distance', 'max_iterations', 'transformation_epsilon', 'min_fitness', 'max_rmse', 'normal_neighbours')
    method: str
    def __copy__(self) -> IcpOptions:
        ...
    def __deepcopy__(self, memo: dict) -> IcpOptions:
        ...
    def __eq__(self, other: typing.Any) -> typing.Any:
        ...
    def __init__(self, **kwargs) -> None:
        """
        Any field by name; the others keep the C++ defaults.
        """
    def __repr__(self) -> str:
        ...
    def todict(self) -> dict:
        """
        The fields as a dict (nested options as dicts, arrays as lists).
        """
    def validate(self) -> None:
        """
        ValueError naming a bad setting.
        """
    @property
    def max_correspondence_distance(self) -> float:
        ...
    @max_correspondence_distance.setter
    def max_correspondence_distance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_iterations(self) -> int:
        ...
    @max_iterations.setter
    def max_iterations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def max_rmse(self) -> float:
        ...
    @max_rmse.setter
    def max_rmse(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def min_fitness(self) -> float:
        ...
    @min_fitness.setter
    def min_fitness(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def normal_neighbours(self) -> int:
        ...
    @normal_neighbours.setter
    def normal_neighbours(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def transformation_epsilon(self) -> float:
        ...
    @transformation_epsilon.setter
    def transformation_epsilon(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def voxel_size(self) -> float:
        ...
    @voxel_size.setter
    def voxel_size(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class SkeletonCalibrationOptions:
    """
    calibrate_from_skeletons()'s settings; the defaults are the C++ core's.
    
    inlier_threshold : metres: a correspondence within this of the RANSAC fit is an inlier.
    min_correspondences : fewer joints Tracked by both sensors is an error.
    seed : of RANSAC's random samples.
    """
    __hash__: typing.ClassVar[None] = None
    __match_args__: typing.ClassVar[tuple] = ('inlier_threshold', 'min_correspondences', 'seed')
    def __copy__(self) -> SkeletonCalibrationOptions:
        ...
    def __deepcopy__(self, memo: dict) -> SkeletonCalibrationOptions:
        ...
    def __eq__(self, other: typing.Any) -> typing.Any:
        ...
    def __init__(self, **kwargs) -> None:
        """
        Any field by name; the others keep the C++ defaults.
        """
    def __repr__(self) -> str:
        ...
    def todict(self) -> dict:
        """
        The fields as a dict (nested options as dicts, arrays as lists).
        """
    @property
    def inlier_threshold(self) -> float:
        ...
    @inlier_threshold.setter
    def inlier_threshold(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def min_correspondences(self) -> int:
        ...
    @min_correspondences.setter
    def min_correspondences(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def seed(self) -> int:
        ...
    @seed.setter
    def seed(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class DepthCamera:
    """
    An OpenNI2 depth stream: a sensor's URI, an .oni recording's path, or "Dummy" (OpenNI2's test
    device). ``read()`` -> ((H, W) uint16 millimetres, timestamp_us); ``intrinsics`` is
    (fx, fy, cx, cy) from the reported field of view, or None when the device reports none.
    """
    def __init__(self, uri: str) -> None:
        ...
    def read(self, timeout_ms: typing.SupportsInt | typing.SupportsIndex = 2000) -> tuple[numpy.typing.NDArray[numpy.uint16], int]:
        ...
    def start_recording(self, path: os.PathLike | str | bytes) -> None:
        """
        Records every frame read from now on into an .oni file.
        """
    def stop_recording(self) -> None:
        ...
    @property
    def height(self) -> int:
        ...
    @property
    def intrinsics(self) -> typing.Any:
        ...
    @property
    def recorded_frames(self) -> int:
        """
        depth frames in an .oni recording; -1 for a live device
        """
    @property
    def uri(self) -> str:
        ...
    @property
    def width(self) -> int:
        ...
class ServerOption:
    """
    One option of the server (mvmocap-server --help, --config, mm.Server).
    """
    def __repr__(self) -> str:
        ...
    @property
    def default(self) -> str:
        """
        as text; '' for none
        """
    @property
    def help(self) -> str:
        ...
    @property
    def metavar(self) -> str:
        """
        what its value is, e.g. 'MS'; '' for a switch
        """
    @property
    def name(self) -> str:
        """
        the flag without its dashes, e.g. 'sync-window'
        """
    @property
    def repeatable(self) -> bool:
        """
        may be given more than once
        """
class SensorStats:
    """
    One sensor's counters in the server (docs/protocol.md).
    """
    def __repr__(self) -> str:
        ...
    @property
    def buffered(self) -> int:
        """
        fusing at instants: its frames held for interpolation (bounded)
        """
    @property
    def clock_offset_us(self) -> int:
        """
        server clock - sensor clock (with the least network delay, without its pipeline latency)
        """
    @property
    def clock_steps(self) -> int:
        """
        steps of its clock found (offset estimated anew)
        """
    @property
    def clock_suspect(self) -> int:
        """
        frames far later than its offset allows (delayed, or a clock set back): not fused
        """
    @property
    def drift_ppm(self) -> float:
        """
        its clock's drift against the server's, ppm (positive: it runs slow); 0 until fitted
        """
    @property
    def dropouts(self) -> int:
        """
        times it went silent
        """
    @property
    def duplicate(self) -> int:
        ...
    @property
    def forged(self) -> int:
        """
        a tag this sensor's key did not make
        """
    @property
    def late(self) -> int:
        """
        captured before the last fused frame: dropped
        """
    @property
    def latency_p50_us(self) -> float:
        """
        median capture-to-send latency of its last 1024 frames, its own clock; -1: unknown (version 1)
        """
    @property
    def latency_p99_us(self) -> float:
        """
        99th percentile of the same; -1: unknown
        """
    @property
    def live(self) -> bool:
        """
        sending now (not silent past the sensor timeout)
        """
    @property
    def malformed(self) -> int:
        ...
    @property
    def out_of_order(self) -> int:
        ...
    @property
    def protocol_version(self) -> int:
        """
        of its last datagram (1: no age at send, its latency is inside its offset)
        """
    @property
    def received(self) -> int:
        """
        datagrams taken
        """
    @property
    def rejected(self) -> int:
        """
        of another joint count than the model's
        """
    @property
    def replayed(self) -> int:
        ...
    @property
    def sensor_id(self) -> int:
        ...
    @property
    def unauthenticated(self) -> int:
        """
        unsigned although the server has keys
        """
    @property
    def wrong_source(self) -> int:
        """
        from another address than the rig's source
        """
class ServerStats:
    """
    The server's statistics: per sensor, and what no sensor is charged with.
    """
    @staticmethod
    def from_json(text: str) -> ServerStats:
        """
        From to_json()'s text (mvmocap-server's 'stats {...}' lines).
        """
    def __repr__(self) -> str:
        ...
    def __str__(self) -> str:
        ...
    def sensor(self, sensor_id: typing.SupportsInt | typing.SupportsIndex) -> SensorStats:
        """
        One sensor's counters (KeyError when it never sent).
        """
    def to_json(self) -> str:
        ...
    @property
    def fused_bodies(self) -> int:
        ...
    @property
    def fused_frames(self) -> int:
        ...
    @property
    def latency_max_us(self) -> float:
        ...
    @property
    def latency_p50_us(self) -> float:
        """
        last datagram in -> fused frame out
        """
    @property
    def latency_p99_us(self) -> float:
        ...
    @property
    def malformed_unattributed(self) -> int:
        """
        bad datagrams whose sensor id could not be read
        """
    @property
    def over_sensor_limit(self) -> int:
        ...
    @property
    def profile(self) -> str:
        """
        'given' (--profile), 'learning' (online, not steady yet) or 'learned'
        """
    @property
    def profile_bones_steady(self) -> int:
        ...
    @property
    def recorded_bytes(self) -> int:
        """
        whole records in the recording file
        """
    @property
    def recording_error(self) -> str:
        """
        why recording stopped, or ''
        """
    @property
    def sensors(self) -> list[SensorStats]:
        """
        [SensorStats], by sensor id
        """
    @property
    def unknown_sensor(self) -> int:
        """
        of sensor ids outside the rig / key file
        """
class ServerSettings:
    """
    The server's settings as mvmocap-server's flags give them: apply(name, value) for each (names as in
    server_options(), values as text), apply_config(json_text) for a --config file.
    """
    def __init__(self) -> None:
        ...
    def apply(self, name: str, value: str) -> None:
        ...
    def apply_arguments(self, options: collections.abc.Sequence[tuple[str, str]]) -> None:
        """
        [(name, value), ...] in command-line order: ('config', PATH) reads a --config file; a repeatable option given here replaces the config file's list.
        """
    def apply_config(self, json_text: str, origin: str = 'config') -> None:
        ...
    @property
    def output(self) -> list[str]:
        """
        the fused frames' destinations so far
        """
    @property
    def raw_output(self) -> list[str]:
        ...
class FusedOutput:
    """
    A fused frame the engine emits: .frame, its .datagram, .last_arrival_us.
    """
    @property
    def datagram(self) -> bytes:
        ...
    @property
    def frame(self) -> Frame:
        ...
    @property
    def last_arrival_us(self) -> int:
        ...
class EngineOutput:
    """
    What one engine call asks the transport to do.
    """
    @property
    def accepted(self) -> bool:
        """
        the datagram was taken (forward it, record it)
        """
    @property
    def fused(self) -> list[FusedOutput]:
        """
        [FusedOutput] to send and record, in order
        """
    @property
    def log(self) -> list[str]:
        """
        lines for the operator
        """
class Engine:
    """
    The server's engine without sockets or clocks: datagrams go in with the arrival time (microseconds,
    any monotonic clock) and source address a caller gives; what to forward, send and record comes out.
    For tests, simulations and replays at any speed; mm.Server runs the real UDP server.
    """
    def __init__(self, settings: ServerSettings) -> None:
        ...
    def flush(self, now_us: typing.SupportsInt | typing.SupportsIndex) -> EngineOutput:
        """
        Emits every open group.
        """
    def receive(self, data: bytes, now_us: typing.SupportsInt | typing.SupportsIndex, source: str = '') -> EngineOutput:
        """
        A datagram that arrived at now_us from source ('IP:PORT'; '' for none).
        """
    def stats(self) -> ServerStats:
        ...
    def tick(self, now_us: typing.SupportsInt | typing.SupportsIndex) -> EngineOutput:
        """
        Emits the groups whose wait is over.
        """
    @property
    def next_deadline(self) -> int:
        ...
    @property
    def warnings(self) -> list[str]:
        ...
class _Server:
    """
    The UDP server in this process (use mvmocap.Server).
    """
    def __init__(self, settings: ServerSettings) -> None:
        ...
    def on_log(self, sink: collections.abc.Callable[[str], None]) -> None:
        """
        sink(line) is called (with the GIL) for every log line, from run()'s thread.
        """
    def run(self) -> None:
        """
        Serves until stop(); then fuses what is pending and closes the recording. Without the GIL.
        """
    def stats(self) -> ServerStats:
        ...
    def stop(self) -> None:
        ...
    @property
    def address(self) -> str:
        ...
def _read_recording(arg0: str) -> RecordingContents:
    ...
def azure_kinect() -> SkeletonModel:
    """
    The Azure Kinect joint set: 32 joints in k4abt order, rooted at PELVIS.
    """
def bodies_at_instants(capture_us: typing.Any, positions: typing.Any, states: typing.Any, instants_us: typing.Any) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.uint8], numpy.typing.NDArray[numpy.uint8]]:
    """
    One sensor's single-body frames brought to the given instants by the server's own rule for fusion at
    instants (docs/method.md, "Bodies at an output instant"): for fusing arrays offline as the server
    fuses streams. capture_us (F,) increasing, positions (F, N, 3), states (F, N), instants_us (T,)
    non-decreasing, all on one clock. Returns (positions (T, N, 3), states (T, N), kind (T,)): kind 1
    where the body was taken as it is (a frame within 1 ms) or interpolated, 2 where predicted past the
    newest frame (for at most one frame interval), 0 where none (states 0, positions 0).
    """
def calibrate_from_skeletons(pos_a: typing.Any, states_a: typing.Any, pos_b: typing.Any, states_b: typing.Any, *, options: typing.Any = None, **kwargs) -> Transform:
    """
    The pose of sensor b in sensor a's frame from skeletons both saw at the same time: frame f of
    (F, N, 3) / (F, N) arrays a and b simultaneous. Joints Tracked by both are correspondences;
    RANSAC (`inlier_threshold` metres), then least squares on the inliers. Returns a Transform mapping
    b's coordinates into a's, with .rms, .inliers (per correspondence) and .num_inliers. ValueError
    when fewer than `min_correspondences` joints qualify or they are degenerate.
    
    options : SkeletonCalibrationOptions, optional (its defaults otherwise).
    **fields : any of its fields by name (``inlier_threshold=0.1``); they override ``options``.
    """
def confidence_terms(positions: typing.Any, states: typing.Any, model: SkeletonModel, profile: typing.Any = None, *, options: typing.Any = None, **kwargs) -> dict:
    """
    Every confidence term on its own, for diagnostics: positions (K, N, 3), states (K, N) ->
    {'state', 'bone_length', 'range_of_motion', 'total'}, each (K, N). Without a profile the
    bone-length term is 1 and the ranges of motion are the model's defaults. options: ConfidenceOptions;
    **settings: any of its fields by name (``bone_scale=0.05``).
    """
def decode_frame(data: typing_extensions.Buffer, *, key: typing.Any = None) -> Frame:
    """
    Decodes a datagram; ValueError with the reason for a bad one. With a key, also checks that the datagram is signed with it.
    """
def depth_to_points(depth: typing.Annotated[numpy.typing.ArrayLike, numpy.uint16], intrinsics: typing.Any, min_depth: typing.SupportsFloat | typing.SupportsIndex = 0.5, max_depth: typing.SupportsFloat | typing.SupportsIndex = 4.5, convention: str = 'kinect') -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
    """
    A (H, W) depth image in millimetres (0 = no reading) to (P, 3) points in metres, with intrinsics
    (fx, fy, cx, cy) in pixels. convention "kinect": Kinect camera space (x to the sensor's left, y up,
    z forward), the skeletons' space; "optical": x right, y down (PCL, OpenNI, OpenCV).
    """
def encode_frame(sensor_id: typing.SupportsInt | typing.SupportsIndex, sequence: typing.SupportsInt | typing.SupportsIndex, timestamp_us: typing.SupportsInt | typing.SupportsIndex, positions: typing.Any, states: typing.Any, body_ids: typing.Any = None, confidence: typing.Any = None, *, key: typing.Any = None, age_us: typing.SupportsInt | typing.SupportsIndex = 0, version: typing.SupportsInt | typing.SupportsIndex = 2) -> bytes:
    """
    Encodes one sensor frame as a datagram (docs/protocol.md).
    
    positions: (B, N, 3) metres in the sensor's camera space; states: (B, N); body_ids: (B,) integers
    (default 0..B-1); confidence: optional (B, N); key: this sensor's shared key (bytes): the datagram
    is signed with HMAC-SHA256. age_us: microseconds from the capture to this send, on the
    sender's clock (its pipeline latency; default 0: sent as it was captured, or unknown). version: 2
    (default) or 1, the old header without the age. ValueError naming what is wrong (shapes, states, NaN/inf where a
    joint is tracked, more than the protocol's 8192 bytes, a key of the wrong size).
    """
def find_floor(points: typing.Any, up: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., threshold: typing.SupportsFloat | typing.SupportsIndex = 0.02) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"], float, int]:
    """
    The floor plane by RANSAC: (normal pointing up, offset, inlier count) with normal . x + offset = 0.
    """
def floor_aligned_world(normal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], offset: typing.SupportsFloat | typing.SupportsIndex) -> Transform:
    """
    T_world_reference for a world with Y up along the floor normal and its origin on the floor below the sensor.
    """
def generate_key(size: typing.SupportsInt | typing.SupportsIndex = 32) -> bytes:
    """
    A new random key (bytes) from the operating system's generator.
    """
def icp(source: typing.Any, target: typing.Any, init: typing.Any = None, *, options: typing.Any = None, **kwargs) -> IcpResult:
    """
    Refines the pose of `source` (P, 3) against `target` (Q, 3), starting from `init` (a Transform or a
    4x4 matrix mapping source onto target). PCL ICP after a `voxel_size` downsampling, coarse to fine:
    the correspondence distance starts at `max_correspondence_distance` and halves down to twice the
    voxel size (coarse levels on coarser grids: an eighth of their distance), correspondences beyond
    it rejected, up to `max_iterations` per level. Point-to-plane uses normals from each point's
    `normal_neighbours` neighbours (multithreaded).
    
    options : IcpOptions, optional (its defaults otherwise).
    **fields : any field of IcpOptions by name (``method="point_to_point"``, ``voxel_size=0.02``);
        they override ``options``.
    
    Returns an IcpResult (.T_target_source, .fitness, .rmse, .converged, .iterations). Raises
    CalibrationError rather than return an untrustworthy result: fitness below `min_fitness`, no
    convergence, or an RMSE above `max_rmse` (0: two thirds of the final distance).
    """
def intrinsics_from_fov(width: typing.SupportsInt | typing.SupportsIndex, height: typing.SupportsInt | typing.SupportsIndex, hfov_deg: typing.SupportsFloat | typing.SupportsIndex, vfov_deg: typing.SupportsFloat | typing.SupportsIndex) -> tuple[float, float, float, float]:
    ...
def joint_angles(positions: typing.Any, states: typing.Any, model: SkeletonModel) -> numpy.typing.NDArray[numpy.float64]:
    """
    Joint angles in degrees, one per ``model.angle_names``: positions (N, 3) or (F, N, 3), states
    (N,) or (F, N) -> (A,) or (F, A); NaN where a needed joint is NotTracked or the angle is undefined.
    """
def joint_mapping(from_model: SkeletonModel, to_model: SkeletonModel) -> numpy.typing.NDArray[numpy.int64]:
    """
    For each joint of ``to_model``, the joint of ``from_model`` at the same place of the body, or -1:
    (N_to,) int64. By name (case, '_' and '-' ignored), and Kinect v2's SpineBase, SpineMid and
    SpineShoulder as Azure Kinect's PELVIS, SPINE_NAVEL and SPINE_CHEST.
    """
def kinect_v2() -> SkeletonModel:
    """
    The Kinect v2 joint set: 25 joints in JointType order, rooted at SpineBase.
    """
def list_devices() -> list:
    """
    Depth devices OpenNI2 sees (not recordings or the Dummy device: open those by name).
    """
def median_depth(frames: typing.Annotated[numpy.typing.ArrayLike, numpy.uint16]) -> numpy.typing.NDArray[numpy.uint16]:
    """
    Per-pixel median of (F, H, W) depth frames, ignoring zeros.
    """
def method_needs_profile(method: str) -> bool:
    ...
def methods() -> list[str]:
    """
    Names of the fusion methods.
    """
def optimize_pose_graph(initial: list, fixed: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex], edges: list, priors: list = [], planes: list = [], *, max_iterations: typing.SupportsInt | typing.SupportsIndex = 100) -> dict:
    """
    A pose graph on SE(3) solved jointly (Levenberg-Marquardt). Node k's pose is T_world_node; errors
    are left perturbations [rotation rad, translation m].
    
    initial : K Transforms (or 4x4 matrices), the starting poses T_world_node.
    fixed : node indices held where they are (the reference sensor).
    edges : (from, to, T_from_to, information (6, 6) in `from`'s frame): one node's pose measured in
        another's frame, e.g. an ICP result (source `to`, target `from`) and its `information`.
    priors : (node, T_world_node, information (6, 6) in the world frame), e.g. a skeleton fit.
    planes : (node, (normal, offset) in the node's frame, (normal, offset) in the world, angle_sigma rad,
        offset_sigma m): a plane the node sees (its floor) that must be the world's.
    
    Returns {"poses": K Transforms, "covariance": (K, 6, 6) (zero for fixed nodes), "initial_cost",
    "final_cost", "iterations"}. ValueError for a node out of range or a free node left unconstrained.
    """
def read_key_file(path: str) -> dict:
    """
    A key file (lines '<sensor id> <key as hex>') as {sensor id: key bytes}; OSError naming the line.
    """
def read_point_cloud(path: os.PathLike | str | bytes) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
    """
    Reads a .pcd or .ply cloud as (P, 3) float64 metres; NaN points are dropped.
    """
def rigid_transform(src: typing.Any, dst: typing.Any, weights: typing.Any = None, *, ransac: typing.Any = False, **kwargs) -> Transform:
    """
    Least-squares rigid transform mapping src onto dst (Kabsch/Umeyama, no scale, no reflection).
    
    Parameters
    ----------
    src, dst : (M, 3) arrays, metres; M >= 3 non-collinear pairs.
    weights : (M,) non-negative array, optional.
    ransac : True to reject outlier pairs first, or RansacOptions (its defaults otherwise: no RANSAC).
    **fields : any field of RansacOptions by name (``inlier_threshold=0.02``, ``seed=3``); they
        override ``ransac``'s.
    
    Returns
    -------
    Transform with ``.rms`` (weighted RMS residual over the inliers), ``.inliers`` and
    ``.num_inliers``. ValueError on fewer than 3 pairs, collinear points, NaN or inf.
    """
def server_options() -> list[ServerOption]:
    """
    The server's options, in mvmocap-server --help order.
    """
def voxel_downsample(points: typing.Any, voxel_size: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
    ...
def write_key_file(path: str, keys: dict) -> None:
    """
    Writes {sensor id: key bytes} as a key file, atomically, mode 0600.
    """
def write_point_cloud(path: os.PathLike | str | bytes, points: typing.Any) -> None:
    """
    Writes (P, 3) points as binary .pcd or .ply (by extension).
    """
DEPTH_RANGE_M: tuple = (0.5, 4.5)
FUSED_SENSOR_ID: int = 65535
MAX_DATAGRAM: int = 8192
__version__: str = '0.1.0'
