"""Makes the pictures of docs/outputs.md from a demo run: Rerun's web viewer on the demo's
recording (a screenshot in Debian's headless Chromium), `mvmocap picture` frames, and the demo's
plots. Usage: .venv/bin/python scripts/doc_pictures.py [--demo DIR] [--out docs/img]"""

import argparse
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def viewer_screenshot(recording: Path, rig: Path, out: Path, seconds: float = 20.0) -> None:
    from playwright.sync_api import sync_playwright

    web, grpc = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "mvmocap.cli", "view", str(recording), "--rig", str(rig), "--web",
                             "--port", str(web), "--grpc-port", str(grpc)], stdout=subprocess.PIPE, text=True)
    try:
        url = re.search(r"open (http://\S+)", proc.stdout.readline()).group(1)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium"), headless=True,
                                        args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
            page = browser.new_page(viewport={"width": 1400, "height": 850})
            page.goto(url)
            time.sleep(seconds)  # the wasm viewer loads, then draws on the software rasteriser
            page.screenshot(path=str(out))
            browser.close()
    finally:
        proc.terminate()
        proc.wait(10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog="Example: .venv/bin/python scripts/doc_pictures.py --demo mvmocap-demo")
    ap.add_argument("--demo", type=Path, help="an existing `mvmocap demo --out DIR` folder (default: run the demo)")
    ap.add_argument("--out", type=Path, default=Path("docs/img"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    demo = args.demo
    if demo is None:
        demo = Path(tempfile.mkdtemp(prefix="mvmocap-demo-"))
        subprocess.run([sys.executable, "-m", "mvmocap.cli", "demo", "--out", str(demo)], check=True)
    rec, rig = demo / "demo.rec", demo / "rig.json"
    viewer_screenshot(rec, rig, args.out / "viewer.png")
    subprocess.run([sys.executable, "-m", "mvmocap.cli", "picture", str(rec), "--rig", str(rig), "--frames", "40", "120",
                    "200", "--out", str(args.out / "frames.png")], check=True)
    for name in ("fig10_leg_bones.png", "mpjpe_per_joint.png"):
        shutil.copy(demo / name, args.out / name)
    print(f"wrote {', '.join(sorted(p.name for p in args.out.glob('*.png')))} in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
