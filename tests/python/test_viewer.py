"""`mvmocap view`: a recording in Rerun. The .rrd is read back with Rerun's own CLI (`rerun rrd
print`) and must hold the expected entities, each with one row per fused frame; the web viewer
is served over HTTP on 127.0.0.1."""

import os
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.sim import poses as synthetic

from conftest import needs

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
            w.append(mm.encode_frame(1, f, t - 20_000, walk[f][None] - [0.7, 0, 0], st), t + 1000)  # 0.3 m off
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
    assert rows["/world/fused/5"] == 1  # and was cleared from the view then


def test_view_needs_a_destination_and_existing_files(tmp_path):
    rec, rig = two_sensor_recording(tmp_path, frames=3)
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "view", str(rec), "--rig", str(rig)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode != 0 and "--save OUT.rrd" in done.stderr and "Traceback" not in done.stderr
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "view", str(tmp_path / "none.rec"), "--rig", str(rig),
                           "--save", str(tmp_path / "x.rrd")], capture_output=True, text=True, timeout=60)
    assert done.returncode != 0 and "not found" in done.stderr and not (tmp_path / "x.rrd").exists()


def free_port(kind=socket.SOCK_STREAM):
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_port_udp():
    return free_port(socket.SOCK_DGRAM)


CHROMIUM = shutil.which("chromium")


def web_viewer(rec, rig):
    """`mvmocap view --web` started; returns the process and the page's URL."""
    web, grpc = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "mvmocap.cli", "view", str(rec), "--rig", str(rig), "--web",
                             "--port", str(web), "--grpc-port", str(grpc)], stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    url = re.search(r"open (http://\S+)", line)
    assert url and url.group(1).startswith(f"http://127.0.0.1:{web}/?url="), line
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
    return proc, url.group(1)


def sensor_pixels(png: bytes, colour, box) -> int:
    """Pixels within 40 of a sensor's colour inside box (left, top, right, bottom)."""
    import io

    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    left, top, right, bottom = box
    region = image[top:bottom, left:right]
    return int((np.abs(region - colour).max(axis=-1) < 40).sum())


@needs(CHROMIUM is not None, "Debian's chromium is not installed (scripts/install-debian-deps.sh)")
@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.e2e
def test_the_web_viewer_draws_the_skeletons_in_headless_chromium(tmp_path):
    """Rerun's web viewer (WebGL2 on Chromium's SwiftShader software rasteriser) opened in
    Debian's headless Chromium: the 3D view must show the sensors' skeletons in their colours."""
    from playwright.sync_api import sync_playwright

    from mvmocap.viz.viewer import SENSOR_COLOURS

    rec, rig = two_sensor_recording(tmp_path, frames=30)
    proc, url = web_viewer(rec, rig)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                        args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url)
            view = (200, 60, 980, 600)  # the 3D view between the side panels, above the time line
            deadline, drawn = time.monotonic() + 90, {}
            while time.monotonic() < deadline:
                time.sleep(2.0)
                shot = page.screenshot()
                drawn = {s: sensor_pixels(shot, SENSOR_COLOURS[s], view) for s in (0, 1)}
                if min(drawn.values()) > 50:
                    break
            (tmp_path / "web.png").write_bytes(shot)
            browser.close()
        assert min(drawn.values()) > 50, f"sensor colours drawn in the 3D view: {drawn} (screenshot {tmp_path / 'web.png'})"
    finally:
        proc.terminate()
        proc.wait(10)


@pytest.mark.slow
@pytest.mark.e2e
def test_live_view_of_a_running_server(tmp_path):
    """The real server fed by three real clients; the viewer subscribed to its fused and raw
    streams (--output / --raw-output) writes what it saw to an .rrd."""
    from test_server_e2e import sensor_poses, stream, views, warm_up

    poses = sensor_poses()
    mm.Rig(poses, reference=0).save(str(tmp_path / "rig.json"))
    port = free_port_udp()
    out = tmp_path / "live.rrd"
    viewer = subprocess.Popen([sys.executable, "-m", "mvmocap.cli", "view", "--listen", f"127.0.0.1:{port}",
                               "--rig", str(tmp_path / "rig.json"), "--save", str(out), "--frames", "30",
                               "--seconds", "60"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert f"listening on 127.0.0.1:{port}" in viewer.stdout.readline()
        _, camera, states = views(40, poses)
        to_viewer = f"udp://127.0.0.1:{port}"
        with mm.Server(rig=str(tmp_path / "rig.json"), max_wait=250, output=to_viewer,
                       raw_output=to_viewer, binary=True) as srv:
            warm_up(srv, camera, states)
            stream(srv, camera, states)
        stdout, stderr = viewer.communicate(timeout=60)
    finally:
        viewer.kill()
    assert viewer.returncode == 0, stderr
    fused, sensors = map(int, re.search(r"(\d+) fused frames, (\d+) sensor frames", stdout).groups())
    assert fused == 30 and sensors >= 3 * 30
    rows = rows_per_entity(out)
    fused_rows = {k: v for k, v in rows.items() if k.startswith("/world/fused/") and k.endswith("/joints")}
    assert sum(fused_rows.values()) == 30, rows
    for sensor in range(3):
        assert rows[f"/world/sensors/sensor_{sensor}"] == 1
        assert rows[f"/world/views/sensor_{sensor}/joints"] >= 30


def test_live_view_checks_its_arguments(tmp_path):
    def view(*args):
        return subprocess.run([sys.executable, "-m", "mvmocap.cli", "view", *args], capture_output=True, text=True,
                              timeout=60, env={k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")})

    for args, message in [(["--listen", "nowhere"], "expected HOST:PORT"),
                          (["--listen", "127.0.0.1:1", "x.rec", "--save", "a.rrd"], "not both"),
                          (["--listen", f"127.0.0.1:{free_port_udp()}"], "no display"),
                          (["x.rec", "--save", "a.rrd"], "--rig"),
                          (["--listen", "256.1.1.1:9000", "--save", str(tmp_path / "a.rrd")], "--listen 256.1.1.1:9000")]:
        done = view(*args)
        assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr, (args, done.stderr)
    assert not (tmp_path / "a.rrd").exists()
