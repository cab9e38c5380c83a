"""Synthetic Kinect v2 poses with known ground truth, for tests, benchmarks and the bundled sample.

A small forward-kinematics body (adult proportions, metres) that can stand, walk in place and bend
its knees either way. It is not a sensor simulator: ``noisy_views`` only adds Gaussian joint noise
and chosen faults to copies of the ground truth.
"""

from __future__ import annotations

import numpy as np

from .._core import TrackingState, kinect_v2

# Rest pose in the body's own frame: +Y up, the body faces -Z, its right side is at +X
# (a person facing a Kinect, in Kinect camera space). Joint order: Kinect v2 JointType.
_REST = {
    "SpineBase": (0.0, 0.0, 0.0), "SpineMid": (0.0, 0.30, 0.0), "Neck": (0.0, 0.62, 0.0),
    "Head": (0.0, 0.78, 0.0), "SpineShoulder": (0.0, 0.55, 0.0),
    "ShoulderLeft": (-0.18, 0.50, 0.0), "ShoulderRight": (0.18, 0.50, 0.0),
    "HipLeft": (-0.09, -0.05, 0.0), "HipRight": (0.09, -0.05, 0.0),
}
_UPPER_ARM, _FOREARM, _HAND, _TIP, _THIGH, _SHIN = 0.28, 0.25, 0.07, 0.08, 0.43, 0.40


def _rot_x(angle):
    """Rotation about X by angle (radians): positive tilts -Y (down) towards -Z (forward)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def pose(hip_flexion=(0.0, 0.0), knee_flexion=(0.0, 0.0), shoulder_flexion=(0.0, 0.0),
         elbow_flexion=(0.0, 0.0), arm_abduction_deg=10.0) -> np.ndarray:
    """One Kinect v2 skeleton (25, 3) in the body frame; angles in degrees, (left, right) pairs.

    Knee flexion > 0 bends the knee the natural way (shank behind the thigh); < 0 the impossible way.
    """
    model = kinect_v2()
    out = np.zeros((25, 3))
    for name, xyz in _REST.items():
        out[model.index(name)] = xyz
    down = np.array([0.0, -1.0, 0.0])
    for side, sx, i in (("Left", -1.0, 0), ("Right", 1.0, 1)):
        # Legs: the thigh swings forward by hip flexion, the shank back by knee flexion.
        hip = out[model.index("Hip" + side)]
        thigh = _rot_x(np.radians(hip_flexion[i])) @ down
        shin = _rot_x(np.radians(hip_flexion[i] - knee_flexion[i])) @ down
        knee = hip + _THIGH * thigh
        ankle = knee + _SHIN * shin
        out[model.index("Knee" + side)] = knee
        out[model.index("Ankle" + side)] = ankle
        out[model.index("Foot" + side)] = ankle + np.array([0.0, -0.05, -0.10])
        # Arms: abducted a little, swung forward by shoulder flexion, forearm by elbow flexion.
        shoulder = out[model.index("Shoulder" + side)]
        ab = np.radians(arm_abduction_deg)
        hang = np.array([sx * np.sin(ab), -np.cos(ab), 0.0])
        upper = _rot_x(np.radians(shoulder_flexion[i])) @ hang
        fore = _rot_x(np.radians(shoulder_flexion[i] + elbow_flexion[i])) @ hang
        elbow = shoulder + _UPPER_ARM * upper
        wrist = elbow + _FOREARM * fore
        hand = wrist + _HAND * fore
        out[model.index("Elbow" + side)] = elbow
        out[model.index("Wrist" + side)] = wrist
        out[model.index("Hand" + side)] = hand
        out[model.index("HandTip" + side)] = hand + _TIP * fore
        out[model.index("Thumb" + side)] = hand + np.array([-sx * 0.03, 0.0, -0.04])
    return out


def place(skeleton: np.ndarray, yaw_deg: float = 0.0, position=(0.0, 0.95, 0.0)) -> np.ndarray:
    """Turns a body-frame skeleton (..., 25, 3) about +Y by yaw and moves its SpineBase to position."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return skeleton @ rot.T + np.asarray(position, dtype=float)


def walking(frames: int, fps: float = 30.0, cadence_hz: float = 0.9, yaw_deg: float = 0.0) -> np.ndarray:
    """(F, 25, 3) world-frame ground truth of walking in place, metres."""
    out = np.empty((frames, 25, 3))
    for f in range(frames):
        ph = 2 * np.pi * cadence_hz * f / fps
        left, right = np.sin(ph), np.sin(ph + np.pi)
        out[f] = place(pose(
            hip_flexion=(25 * left, 25 * right),
            knee_flexion=(30 + 30 * np.cos(ph), 30 + 30 * np.cos(ph + np.pi)),
            shoulder_flexion=(-20 * left, -20 * right),
            elbow_flexion=(20, 20),
        ), yaw_deg=yaw_deg)
    return out


def noisy_views(truth: np.ndarray, sensors: int, noise_m: float = 0.02, seed: int = 0):
    """K noisy, fully Tracked copies of the ground truth (F, N, 3): positions (F, K, N, 3), states (F, K, N)."""
    rng = np.random.default_rng(seed)
    positions = truth[:, None] + rng.normal(0.0, noise_m, size=(truth.shape[0], sensors) + truth.shape[1:])
    states = np.full(positions.shape[:-1], int(TrackingState.TRACKED), dtype=np.uint8)
    return positions, states
