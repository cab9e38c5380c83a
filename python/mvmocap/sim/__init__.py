"""Simulation, ground truth for tests, benchmarks and the demo: `sensors` (virtual Kinect v2
sensors reporting a true motion with a real sensor's errors), `poses` (synthetic Kinect v2 poses
from a small forward-kinematics body), `depth` (depth views of a room ray-cast like a Kinect v2),
`mocap` (optical motion capture as the true motion: BVH, C3D) and `ntu_dataset` (a synthetic data
set in the NTU RGB+D layout). The virtual sensors' public names are re-exported here (`mvmocap.sim.simulate`)."""

from .sensors import (AZURE_KINECT_LATENCY_US, KINECT_V2, KINECT_V2_LATENCY_US, LITERATURE, TIMINGS, ErrorModel,
                      Occluder, SensorOutput, VirtualSensor, capture_times_us, ring_of_sensors, simulate, truth_at)

__all__ = ["Occluder", "ErrorModel", "KINECT_V2", "LITERATURE", "VirtualSensor", "SensorOutput", "ring_of_sensors",
           "simulate", "truth_at", "capture_times_us", "TIMINGS", "KINECT_V2_LATENCY_US", "AZURE_KINECT_LATENCY_US"]
