"""mvmocap capture: a point cloud from a depth sensor (OpenNI2), an .oni recording or a depth image."""

from __future__ import annotations

import json
from pathlib import Path

import mvmocap as mm
from mvmocap import _progress
from mvmocap.calibration.clouds import capture_cloud
from mvmocap.io.depth_images import parse_intrinsics, read_depth_image

from .common import CliError, add_command


def add_to(sub) -> None:
    p = add_command(sub, "capture", help="a point cloud from a depth sensor (OpenNI2), an .oni recording or a depth image",
                    description="Reads depth frames from an OpenNI2 device (a sensor's URI, an .oni recording's "
                                "path, or Dummy, OpenNI2's test device), combines them by per-pixel median and writes "
                                "the cloud (metres, in the sensor's camera space); or converts a 16-bit depth image "
                                "(PNG/TIFF, mm).",
                    example="mvmocap capture --device Dummy --intrinsics 365.5,365.5,160,120 --frames 30 --out view.pcd")
    p.add_argument("--device", help="OpenNI2 device URI, .oni file or Dummy")
    p.add_argument("--depth-image", help="a 16-bit depth image in millimetres instead of a device")
    p.add_argument("--intrinsics", help="fx,fy,cx,cy in pixels (default: from the device's field of view)")
    p.add_argument("--frames", type=int, default=30, help="frames to read")
    p.add_argument("--no-median", action="store_true", help="keep the last frame instead of the median")
    p.add_argument("--min-depth", type=float, default=mm.DEPTH_RANGE_M[0], help="metres")
    p.add_argument("--max-depth", type=float, default=mm.DEPTH_RANGE_M[1], help="metres")
    p.add_argument("--convention", default="kinect", choices=["kinect", "optical"],
                   help="axes: kinect (x left, y up, like the skeletons) or optical (x right, y down)")
    p.add_argument("--record", help="also record the frames read to this .oni file")
    p.add_argument("--out", help="the cloud, .pcd or .ply")
    p.add_argument("--list", action="store_true", help="list the OpenNI2 devices and exit")
    p.add_argument("--json", action="store_true", help="print what was done as JSON")
    p.set_defaults(run=run)


def run(args) -> int:

    if args.list:
        devices = mm.list_devices()
        for d in devices:
            print(f"{d['uri']}\t{d['vendor']} {d['name']}".rstrip())
        if not devices:
            print("no OpenNI2 devices found (recordings and the Dummy device are opened by name)")
        return 0
    if (args.device is None) == (args.depth_image is None):
        raise CliError("give one of --device URI or --depth-image FILE (or --list)")
    if not args.out:
        raise CliError("--out FILE.pcd|.ply is required")
    if Path(args.out).suffix.lower() not in (".pcd", ".ply"):
        raise CliError(f"--out: {args.out} must end in .pcd or .ply")
    k = parse_intrinsics(args.intrinsics)
    if args.depth_image:
        if k is None:
            raise CliError("--depth-image needs --intrinsics fx,fy,cx,cy")
        depth = read_depth_image(args.depth_image)
        points = mm.depth_to_points(depth, k, args.min_depth, args.max_depth, args.convention)
        info = {"depth_image": args.depth_image, "size": [depth.shape[1], depth.shape[0]], "points": int(len(points))}
    else:
        points, info = capture_cloud(args.device, args.frames, k, not args.no_median, args.record,
                                     args.min_depth, args.max_depth, args.convention,
                                     _progress.bar("capturing", unit="frames"))
    if len(points) == 0:
        raise CliError(f"no depth readings between {args.min_depth} and {args.max_depth} m: nothing written")
    mm.write_point_cloud(args.out, points)
    info["out"] = args.out
    print(json.dumps(info) if args.json else f"{info['points']} points -> {args.out}")
    return 0
