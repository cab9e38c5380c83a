"""`mvmocap view`: a recording in Rerun. The .rrd is read back with Rerun's own CLI (`rerun rrd
print`) and must hold the expected entities, each with one row per fused frame; the web viewer
is served over HTTP on 127.0.0.1."""

import re
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap import synthetic

RERUN = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")


def two_sensor_recording(tmp_path, frames=12):
    walk = synthetic.walking(frames) + [0.0, 0.0, 2.5]
    st = np.full((1, 25), 2, np.uint8)
    rig = mm.Rig({0: mm.Transform(), 1: mm.Transform(np.eye(3), [1.0, 0.0, 0.0])}, reference=0)
    rig.save(str(tmp_path / "rig.json"))
    path = tmp_path / "two.rec"
    with mm.RecordingWriter(str(path)) as w:
        for f in range(frames):
            t = 1_700_000_000_000_000 + f * 33_333
            w.append(mm.encode_frame(0, f, t - 10_000, walk[f][None], st), t + 1000)
            w.append(mm.encode_frame(1, f, t - 20_000, walk[f][None] - [1.0, 0, 0], st), t + 1000)
            two = np.stack([walk[f], walk[f] + [2.0, 0, 0]]) if f < 6 else walk[f][None]
            w.append(mm.encode_frame(mm.FUSED_SENSOR_ID, f, t, two, np.repeat(st, len(two), 0),
                                     body_ids=[4, 5][:len(two)]), t + 2000)
    return path, tmp_path / "rig.json"


def rows_per_entity(rrd: Path) -> dict:
    done = subprocess.run([RERUN, "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    rows = {}
    for m in re.finditer(r"with (\d+) rows .*? - (/\S+) - data columns", done.stdout):
        rows[m.group(2)] = rows.get(m.group(2), 0) + int(m.group(1))
    return rows


def test_the_rrd_holds_every_sensor_view_the_fused_people_and_the_rig(tmp_path):
    rec, rig = two_sensor_recording(tmp_path)
    out = tmp_path / "two.rrd"
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "view", str(rec), "--rig", str(rig), "--save", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "12 fused frames" in done.stdout
    rows = rows_per_entity(out)
    for sensor in (0, 1):
        assert rows[f"/world/views/sensor_{sensor}/joints"] == 12
        assert rows[f"/world/views/sensor_{sensor}/bones"] == 12
        assert rows[f"/world/sensors/sensor_{sensor}"] == 1 and rows[f"/world/sensors/sensor_{sensor}/view"] == 1
    assert rows["/world/fused/4/joints"] == 12 and rows["/world/fused/4/bones"] == 12
    assert rows["/world/fused/5/joints"] == 6  # the second person left after 6 frames


def test_view_needs_a_destination_and_existing_files(tmp_path):
    rec, rig = two_sensor_recording(tmp_path, frames=3)
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "view", str(rec), "--rig", str(rig)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode != 0 and "--save OUT.rrd" in done.stderr and "Traceback" not in done.stderr
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "view", str(tmp_path / "none.rec"), "--rig", str(rig),
                           "--save", str(tmp_path / "x.rrd")], capture_output=True, text=True, timeout=60)
    assert done.returncode != 0 and "not found" in done.stderr and not (tmp_path / "x.rrd").exists()


def free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_web_viewer_is_served(tmp_path):
    rec, rig = two_sensor_recording(tmp_path, frames=4)
    web, grpc = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "mvmocap.cli", "view", str(rec), "--rig", str(rig), "--web",
                             "--port", str(web), "--grpc-port", str(grpc)], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert f"http://127.0.0.1:{web}/?url=" in line, line
        deadline = time.monotonic() + 20
        while True:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2).read().decode()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        assert "Rerun" in page
    finally:
        proc.terminate()
        proc.wait(10)
