"""The fake Azure Kinect SDK of tests/fake_k4a: built from its C source with the system's compiler
into a folder mvmocap-sensor is pointed at (--sdk-dir), and the script it plays, written from
bodies in a sensor's camera frame. Used by tests/python/test_sensor.py and bench/sensor.py."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np

import mvmocap as mm

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / "tests" / "fake_k4a"
CC = shutil.which("cc") or shutil.which("gcc")
# Debian's mingw-w64 with POSIX threads (std::thread), for the Windows build.
MINGW_CC, MINGW_CXX = shutil.which("x86_64-w64-mingw32-gcc-posix"), shutil.which("x86_64-w64-mingw32-g++-posix")
FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fPIC", "-shared", "-fvisibility=hidden"]

# Kinect axes (x left, y up, z forward: mvmocap.sim.depth.look_at) to the Azure Kinect depth camera's
# (x right, y down, z forward): half a turn about z.
KINECT_TO_K4A = np.diag([-1.0, -1.0, 1.0])


def _run(*args) -> None:
    done = subprocess.run([*map(str, args)], capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        raise RuntimeError(done.stderr)


def _cc(out: Path, source: str, soname: str, *extra: str) -> None:
    _run(CC, *FLAGS, f"-Wl,-soname,{soname}", "-o", out, SOURCE / source, *extra)


def build(folder: Path, tracker: str = "1.1", record: bool = False) -> Path:
    """libk4a.so.1.4 and a tracker into `folder`: "1.1" (libk4abt.so.1.1), "1.0" (libk4abt.so.1.0),
    "1.0-as-1.1" (1.0's symbols under 1.1's name), "no-pop-result" (1.1 without
    k4abt_tracker_pop_result) or "none"; with `record`, libk4arecord.so.1.4 too (it plays files that
    start with the line "fake recording": write_recording)."""
    if CC is None:
        raise RuntimeError("needs a C compiler (cc or gcc)")
    folder.mkdir(parents=True, exist_ok=True)
    _cc(folder / "libk4a.so.1.4", "fake_k4a.c", "libk4a.so.1.4", "-lpthread", "-lm")
    if record:
        _cc(folder / "libk4arecord.so.1.4", "fake_k4arecord.c", "libk4arecord.so.1.4", f"-L{folder}",
            "-l:libk4a.so.1.4", "-Wl,-rpath,$ORIGIN")
    if tracker == "none":
        return folder
    name = "libk4abt.so.1.0" if tracker == "1.0" else "libk4abt.so.1.1"
    defines = {"1.1": [], "1.0": ["-DFAKE_BT_1_0"], "1.0-as-1.1": ["-DFAKE_BT_1_0"],
               "no-pop-result": ["-DFAKE_WITHOUT_POP_RESULT"]}[tracker]
    _cc(folder / name, "fake_k4abt.c", name, *defines, f"-L{folder}", "-l:libk4a.so.1.4", "-Wl,-rpath,$ORIGIN",
        "-lpthread")
    return folder


def k4a_pose(T_world_kinect) -> mm.Transform:
    """T_world_sensor in the Azure Kinect's camera axes, of a pose in Kinect axes."""
    return mm.Transform(np.asarray(T_world_kinect.rotation) @ KINECT_TO_K4A, np.asarray(T_world_kinect.translation))


def camera_mm(T_world_sensor, world_points: np.ndarray) -> np.ndarray:
    """World points (..., 3), metres, in the sensor's camera frame, millimetres."""
    p = np.asarray(world_points, float)
    return T_world_sensor.inverse().apply(p.reshape(-1, 3)).reshape(p.shape) * 1000.0


def write_script(path: Path, events, *, devices=("000000000001",), queue=3, process_ms=0.0, fail=None,
                 depth_raw=None, depth_size=(320, 288), intrinsics=(252.0, 252.0, 160.0, 144.0), pace=True, epoch_ns=0,
                 sync_jack=(False, False), config_log=None) -> Path:
    """The script (tests/fake_k4a/script.h). `events`: ("frame", t_us, [(body_id, xyz_mm (32, 3),
    confidence (32,)), ...]), ("timeout",), ("unplug", tries) or ("read_error",) (a recording's).
    `fail`: a step that fails ("open", "calibration", "cameras", "tracker", or "pop N": the tracker's
    results fail after N), or several in a tuple. `epoch_ns`: time.monotonic_ns() of the first frame
    (several fakes playing one moment at once); 0: when the cameras start. `sync_jack`: (a cable in
    sync-in, one in sync-out); "fail sync_jack": they do not read. `config_log`: a file each
    k4a_device_start_cameras appends its configuration to (read_config_log)."""
    lines = [f"devices {' '.join(devices)}", f"depth_size {depth_size[0]} {depth_size[1]}",
             "intrinsics " + " ".join(map(str, intrinsics)), f"queue {queue}", f"process_ms {process_ms}",
             f"pace {int(pace)}", f"epoch_ns {int(epoch_ns)}", f"sync_jack {int(sync_jack[0])} {int(sync_jack[1])}"]
    if config_log:
        lines.append(f"config_log {config_log}")
    for step in ((fail,) if isinstance(fail, str) else fail or ()):
        lines.append(f"fail {step}")
    if depth_raw:
        lines.append(f"depth_raw {depth_raw}")
    for event in events:
        if event[0] == "frame":
            lines.append(f"frame {int(event[1])}")
            for body_id, xyz, confidence in event[2]:
                joints = " ".join(f"{x:.3f} {y:.3f} {z:.3f} {int(c)}" for (x, y, z), c in zip(xyz, confidence))
                lines.append(f"body {int(body_id)} {joints}")
        elif event[0] == "timeout":
            lines.append("timeout")
        elif event[0] == "unplug":
            lines.append(f"unplug {int(event[1])}")
        elif event[0] == "read_error":
            lines.append("read_error")
        else:
            raise ValueError(f"unknown event {event[0]!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


def read_config_log(path: Path) -> list[dict]:
    """The configurations the fake k4a_device_start_cameras was given, in order: each a dict of
    k4a_device_configuration_t's fields (ints) and "result" (0 started, 1 refused)."""
    if not path.exists():
        return []
    configs = []
    for line in path.read_text().splitlines():
        words = line.split()
        configs.append({k: int(v) for k, v in zip(words[::2], words[1::2])})
    return configs


def build_no_socket(folder: Path) -> Path:
    """A library to preload (LD_PRELOAD) whose socket() fails with EMFILE."""
    folder.mkdir(parents=True, exist_ok=True)
    _run(CC, *FLAGS, "-o", folder / "no_socket.so", SOURCE / "no_socket.c")
    return folder / "no_socket.so"


def write_recording(path: Path) -> Path:
    """A file the fake libk4arecord opens as a recording: it plays the script's frames."""
    path.write_text("fake recording\n")
    return path


def build_windows(folder: Path) -> Path:
    """mvmocap-sensor.exe cross-compiled for Windows with mingw-w64 (its sources and the C sender's,
    statically linked), and the fake SDK as k4a.dll and k4abt.dll in sdk/, k4abt.dll of 1.0 (no
    k4abt_frame_get_system_timestamp_nsec) in sdk-1.0/. Returns the .exe."""
    include = folder / "include" / "mvmocap"
    include.mkdir(parents=True, exist_ok=True)
    version = re.search(r"project\(mvmocap VERSION ([0-9.]+)", (ROOT / "CMakeLists.txt").read_text()).group(1)
    (include / "version.hpp").write_text((ROOT / "cmake" / "version.hpp.in").read_text()
                                         .replace("@PROJECT_VERSION@", version)
                                         .replace("@MVMOCAP_WITH_PCL_BOOL@", "false")
                                         .replace("@MVMOCAP_WITH_OPENNI2_BOOL@", "false"))
    objects = []
    for source in sorted((ROOT / "cpp" / "src" / "sender").glob("*.c")):
        objects.append(folder / (source.stem + ".o"))
        _run(MINGW_CC, "-std=c99", "-O2", f"-I{ROOT / 'cpp' / 'include'}", "-c", source, "-o", objects[-1])
    exe = folder / "mvmocap-sensor.exe"
    _run(MINGW_CXX, "-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{ROOT / 'cpp' / 'include'}",
         f"-I{folder / 'include'}", *sorted((ROOT / "cpp" / "apps" / "sensor").glob("*.cpp")), *objects, "-static",
         "-lws2_32", "-o", exe)
    threads = ["-static-libgcc", "-Wl,-Bstatic", "-lpthread", "-Wl,-Bdynamic"]
    for name, defines in (("sdk", []), ("sdk-1.0", ["-DFAKE_BT_1_0"])):
        sdk = folder / name
        sdk.mkdir(exist_ok=True)
        _run(MINGW_CC, "-std=c99", "-O2", "-shared", "-o", sdk / "k4a.dll", SOURCE / "fake_k4a.c",
             f"-Wl,--out-implib,{sdk / 'libk4a.dll.a'}", *threads)
        _run(MINGW_CC, "-std=c99", "-O2", "-shared", *defines, "-o", sdk / "k4abt.dll", SOURCE / "fake_k4abt.c",
             f"-L{sdk}", "-lk4a", *threads)
    return exe
