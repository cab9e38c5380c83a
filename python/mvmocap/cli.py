"""The `mvmocap` command line."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import textwrap
import time
from importlib import resources
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap import evaluate, progress
from mvmocap.extras import MissingExtra



def bundled_scene() -> Path:
    return Path(str(resources.files("mvmocap") / "data" / "sample_scene.npz"))


class Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown where there is one; the line breaks of a description or epilog kept (an
    example a line, its continuation indented); options never broken at their hyphens."""

    def _fill_text(self, text, width, indent):
        out = []
        for line in text.splitlines():
            lead = indent + " " * (len(line) - len(line.lstrip()))
            out.append(textwrap.fill(line.strip(), width, initial_indent=lead, break_on_hyphens=False,
                                     subsequent_indent=lead + ("    " if lead.strip() == "" and line[:1] == " " else "")))
        return "\n".join(out)

    def _get_help_string(self, action):
        if action.default in (None, False) or action.default is argparse.SUPPRESS:
            return action.help
        return super()._get_help_string(action)


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


def existing(**files) -> None:
    """CliError naming the first argument whose file is missing (recording="a.rec", rig=...)."""
    for name, value in files.items():
        if value is not None and not Path(value).is_file():
            raise CliError(f"{name.replace('_', '-')}: not found: {value}")


def load_scene(path: Path) -> dict:
    import zipfile

    if not path.is_file():
        raise CliError(f"scene file not found: {path}")
    if not zipfile.is_zipfile(path):
        raise CliError(f"{path}: not an .npz scene (a NumPy archive of arrays; see `mvmocap fuse --help`)")
    try:
        with np.load(path, allow_pickle=False) as data:
            scene = {key: data[key] for key in data.files}
    except (OSError, ValueError) as exc:
        raise CliError(f"{path}: not a readable .npz scene ({exc})") from exc
    for key in ("positions", "states"):
        if key not in scene:
            raise CliError(f"{path}: the scene has no '{key}' array (see `mvmocap fuse --help`)")
    if scene["positions"].ndim != 4 or scene["positions"].shape[-1] != 3:
        raise CliError(f"{path}: 'positions' must be (F, K, N, 3), got {scene['positions'].shape}")
    return scene


def model_of(scene: dict) -> mm.SkeletonModel:
    name = str(scene.get("model", "kinect_v2"))
    return mm.SkeletonModel.builtin(name)


def cmd_fuse(args) -> int:
    path = Path(args.scene) if args.scene else bundled_scene()
    scene = load_scene(path)
    model = model_of(scene)
    positions = scene["positions"].astype(np.float64)
    states = scene["states"]
    if args.profile:
        profile = mm.BodyProfile.load(args.profile, model)
    elif "standing_positions" in scene:
        profile = mm.BodyProfile.measure(scene["standing_positions"].astype(np.float64), scene["standing_states"], model)
    else:
        profile = None
    methods = mm.methods() if args.methods == "all" else [m.strip() for m in args.methods.split(",")]
    for m in methods:
        if m not in mm.methods():
            raise CliError(f"--methods: unknown method '{m}' (known: {', '.join(mm.methods())})")
    leg = evaluate.LEG_BONES if model.name == "kinect_v2" else model.bones
    truth = scene.get("truth")
    results, fused_out = {}, {}
    for method in methods:
        kwargs = {}
        if method == "best_view":
            if "sensor_positions" not in scene:
                print(f"skipping {method}: {path.name} has no 'sensor_positions'", file=sys.stderr)
                continue
            kwargs["sensor_positions"] = scene["sensor_positions"]
        if mm.method_needs_profile(method) and profile is None:
            print(f"skipping {method}: no body profile (give --profile)", file=sys.stderr)
            continue
        fuser = mm.Fuser(model, profile if mm.method_needs_profile(method) else None, method, **kwargs)
        out = fuser.fuse_batch(positions, states)
        fused_out[method] = out.positions
        row = {"tracked_fraction": float(np.mean(out.states > 0))}
        if truth is not None:
            row["mpjpe_mm"] = evaluate.mpjpe_mm(out.positions, truth)
        if profile is not None:
            row["leg_bone_error_mm"] = evaluate.bone_error_mm(out.positions, model, profile, leg)
            row["bone_error_mm"] = evaluate.bone_error_mm(out.positions, model, profile)
        results[method] = row
    report = {"scene": str(path) if args.scene else "bundled sample scene", "frames": int(positions.shape[0]), "sensors": int(positions.shape[1]),
              "methods": results}
    if args.save:
        from .fileio import atomic_path

        save = args.save if args.save.endswith(".npz") else args.save + ".npz"  # as numpy names it
        with atomic_path(save) as tmp:
            np.savez_compressed(tmp, **{f"fused_{m}": p for m, p in fused_out.items()})
        report["saved"] = save
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print_table(report)
    return 0


def print_table(report: dict) -> None:
    print(f"{report['scene']}: {report['frames']} frames x {report['sensors']} sensors")
    columns = [("mpjpe_mm", "MPJPE mm"), ("leg_bone_error_mm", "leg bone err mm"),
               ("bone_error_mm", "all bones err mm"), ("tracked_fraction", "tracked")]
    present = [c for c in columns if any(c[0] in r for r in report["methods"].values())]
    print(f"{'method':<12}" + "".join(f"{title:>18}" for _, title in present))
    for method, row in report["methods"].items():
        cells = "".join(f"{row[key]:>18.3f}" if key in row else f"{'-':>18}" for key, _ in present)
        print(f"{method:<12}{cells}")
    if "saved" in report:
        print(f"fused skeletons written to {report['saved']}")


def cmd_profile(args) -> int:
    scene = load_scene(Path(args.scene))
    model = model_of(scene)
    if args.sensor is None:
        if "standing_positions" not in scene:
            raise CliError(f"{args.scene}: no 'standing_positions'; choose a sensor's frames with --sensor K")
        positions, states = scene["standing_positions"], scene["standing_states"]
    elif args.sensor == "all":
        f, k, n, _ = scene["positions"].shape
        positions = np.swapaxes(scene["positions"], 0, 1).reshape(k * f, n, 3)
        states = np.swapaxes(scene["states"], 0, 1).reshape(k * f, n)
    else:
        k = scene["positions"].shape[1]
        try:
            sensor = int(args.sensor)
        except ValueError:
            raise CliError(f"--sensor: a sensor number or 'all', not {args.sensor!r}") from None
        if not 0 <= sensor < k:
            raise CliError(f"--sensor: {sensor} is not a sensor of this scene (0..{k - 1})")
        positions, states = scene["positions"][:, sensor], scene["states"][:, sensor]
    profile = mm.BodyProfile.measure(positions.astype(np.float64), states, model, min_frames=args.min_frames)
    profile.save(args.out)
    print(f"measured {sum(f > 0 for f in profile.bone_frames)} bones from {positions.shape[0]} frames -> {args.out}")
    for parent, child in model.bones:
        print(f"  {model.joint_names[parent]:>14} - {model.joint_names[child]:<14} "
              f"{profile.bone_lengths[child] * 1000:7.1f} mm  (spread {profile.bone_spread[child] * 1000:.1f} mm, "
              f"{profile.bone_frames[child]} frames)")
    return 0


SERVE_HELP = """
mvmocap serve adds (relayed by this Python process, which then runs the server as a child):
  --lsl NAME                the fused skeleton as a Lab Streaming Layer outlet NAME (pylsl)
  --osc HOST:PORT           the fused skeleton as OSC messages to HOST:PORT (python-osc)
                            (channel layout and addresses: docs/protocol.md, "Live streams")
"""


def _take_stream_flags(argv: list[str]) -> tuple[list[str], str | None, str | None]:
    rest, lsl, osc = [], None, None
    i = 0
    while i < len(argv):
        flag = argv[i]
        name, eq, value = flag.partition("=")
        if name in ("--lsl", "--osc"):
            if not eq:
                if i + 1 >= len(argv) or argv[i + 1].startswith("--"):
                    raise CliError(f"{name} needs a value")
                value = argv[i + 1]
                i += 1
            if name == "--lsl":
                lsl = value
            else:
                osc = value
        else:
            rest.append(flag)
        i += 1
    return rest, lsl, osc


def cmd_serve(args) -> int:
    import os

    from .net import parse_endpoint, server_binary

    rest, lsl, osc = _take_stream_flags(list(args.server_args))
    binary = server_binary()
    if "-h" in rest or "--help" in rest:
        import subprocess

        subprocess.run([binary, "--help"], check=False)
        print(SERVE_HELP)
        return 0
    if lsl is None and osc is None:
        os.execv(binary, [binary, *rest])  # the native server as it is
    from .net import Server
    from .streams import LslOutlet, OscSender, relay

    outlets = []
    if lsl is not None:
        outlets.append(LslOutlet(lsl))
    if osc is not None:
        outlets.append(OscSender(*parse_endpoint(osc, "--osc")))
    import signal

    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))  # stop the child too
    server = Server(listen="0.0.0.0:9750", binary=True, extra=rest, echo=True, start=False)
    server.start()
    what = ", ".join(([f"LSL outlet '{lsl}'"] if lsl is not None else []) + ([f"OSC to {osc}"] if osc else []))
    print(f"mvmocap serve: relaying the fused frames to {what}; Ctrl-C stops", file=sys.stderr, flush=True)
    try:
        while server.running:  # frames() ends after 0.5 s without one
            relay(server.frames(timeout=0.5), outlets)
    except KeyboardInterrupt:
        pass
    finally:
        code = server.stop()
        server.close()
    return code


def cmd_replay(args) -> int:
    from .net import parse_endpoint
    from .replay import load_tracks, replay

    host, port = parse_endpoint(args.to, "--to")
    model = mm.SkeletonModel.builtin(args.model) if args.model in ("kinect_v2", "azure_kinect") else \
        mm.SkeletonModel.load(args.model)
    tracks = load_tracks(args.files, model)
    frames = sum(len(t.times_us) for t in tracks)
    duration = max(float(t.times_us[-1] - t.times_us[0]) for t in tracks) / 1e6 / args.speed * args.loop
    print(f"replaying {len(tracks)} sensors ({', '.join(str(t.sensor_id) for t in tracks)}), {frames} frames, "
          f"to {host}:{port} at {args.speed:g}x: about {duration:.1f} s", file=sys.stderr)

    keys = mm.read_key_file(args.keys) if args.keys else None
    sent = replay(tracks, host, port, speed=args.speed, loops=args.loop, keep_timestamps=args.keep_timestamps,
                  progress=progress.bar("replaying", args.quiet, "datagrams"), keys=keys)
    print(f"sent {sent} datagrams")
    return 0


def cmd_keys(args) -> int:
    out = Path(args.out)
    if out.exists() and not args.force:
        raise ValueError(f"--out: {out} exists (its keys would be lost); --force replaces it")
    if len(set(args.sensors)) != len(args.sensors):
        raise ValueError("--sensors: a sensor id is given twice")
    mm.write_key_file(str(out), {s: mm.generate_key(args.bytes) for s in args.sensors})
    print(f"wrote {len(args.sensors)} keys to {out} (mode 0600; keep it secret)")
    return 0


def cmd_export(args) -> int:
    from .export import export

    existing(recording=args.recording, profile=args.profile)
    path = Path(args.recording)
    fmt = args.format or Path(args.out).suffix.lstrip(".").lower()
    if fmt not in ("csv", "trc", "c3d", "bvh"):
        raise CliError(f"--out {args.out}: give --format, or a name ending in .csv, .trc, .c3d or .bvh")
    profile = mm.BodyProfile.load(args.profile, mm.kinect_v2()) if args.profile else None
    track = export(path, fmt, args.out, body_id=args.body, profile=profile)
    print(f"wrote {args.out}: body {track.body_id}, {track.frames} frames at {track.rate_hz:.1f} Hz ({fmt})")
    return 0


def cmd_picture(args) -> int:
    from .picture import frames_png

    existing(recording=args.recording, rig=args.rig)
    drawn = frames_png(args.recording, args.rig, args.frames, args.out)
    print(f"wrote {args.out}: " + "; ".join(f"fused frame {k} with sensors {', '.join(map(str, s)) or 'none'}"
                                            for k, s in drawn.items()))
    return 0


def cmd_view(args) -> int:
    import os

    from . import viewer

    live = args.listen is not None
    if live == (args.recording is not None):
        raise CliError("give a RECORDING to view, or --listen HOST:PORT for a running server's stream, not both")
    if not live and not args.rig:
        raise CliError("--rig: a recording is viewed with its rig (the one its server ran with)")
    if not live and (args.frames is not None or args.seconds is not None):
        raise CliError("--frames and --seconds are for --listen (a recording is logged whole)")
    existing(recording=args.recording, rig=args.rig)
    sock = viewer.listen_socket(args.listen) if live else None
    spawn = not args.save and not args.web
    if spawn and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise CliError("no display for Rerun's viewer: say --save OUT.rrd (open it later with `rerun OUT.rrd`) or "
                       "--web (a viewer in the browser)")
    if args.save and not live:
        count = viewer.save_rrd(args.recording, args.rig, args.save,
                                progress=progress.bar("writing the .rrd", unit="frames"))
        print(f"wrote {args.save}: {count} fused frames (open it with: rerun {args.save})")
        if not args.web:
            return 0
    from .extras import require
    from .fileio import atomic_path

    rr = require("rerun", "mvmocap view")

    rig = mm.Rig.load(args.rig) if args.rig else None
    stream = rr.RecordingStream("mvmocap")
    with atomic_path(args.save) if live and args.save else contextlib.nullcontext() as tmp:
        sinks = []
        if live and args.save:
            sinks.append(rr.FileSink(str(tmp)))
        if args.web:  # only on this machine: the viewer shows what the sensors see
            server = rr.GrpcServerSink("127.0.0.1", args.grpc_port)
            sinks.append(server)
            grpc = server.uri
            rr.serve_web_viewer(web_port=args.port, open_browser=False, connect_to=grpc)
            from urllib.parse import quote

            where = f"http://127.0.0.1:{args.port}/?url={quote(grpc, safe='')}"
        if spawn:
            rr.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        if sinks:
            stream.set_sinks(*sinks)
        if not live:
            count = viewer.log_recording(args.recording, rig, recording=stream,
                                         progress=progress.bar("logging", unit="frames"))
            stream.flush()
            print(f"serving {count} fused frames: open {where} ; Ctrl-C stops" if args.web
                  else f"{count} fused frames sent to the viewer", flush=True)
            try:
                while args.web:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                pass
            return 0
        print(f"listening on {args.listen} for a server's --output (fused) and --raw-output (sensors)"
              + (f"; open {where}" if args.web else "") + (f"; writing {args.save}" if args.save else "")
              + "; Ctrl-C stops", flush=True)
        try:
            counts = viewer.log_live(sock, rig, recording=stream, frames=args.frames, seconds=args.seconds)
        finally:
            sock.close()
        stream.flush()
        if live and args.save:
            stream.disconnect()
    print(f"{counts['fused']} fused frames, {counts['sensor']} sensor frames"
          + "".join(f", {v} {k.replace('_', ' ')}" for k, v in counts.items() if k in ("bad", "unknown_sensor") and v)
          + (f"; wrote {args.save}" if args.save else ""))
    return 0


def cmd_capture(args) -> int:
    from .calibrate import capture_cloud, parse_intrinsics, read_depth_image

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
                                     progress.bar("capturing", unit="frames"))
    if len(points) == 0:
        raise CliError(f"no depth readings between {args.min_depth} and {args.max_depth} m: nothing written")
    mm.write_point_cloud(args.out, points)
    info["out"] = args.out
    print(json.dumps(info) if args.json else f"{info['points']} points -> {args.out}")
    return 0


def cmd_calibrate(args) -> int:
    from .calibrate import pair_frames, read_pairs, update_rig
    from .replay import load_tracks

    report = {"reference": args.reference_id, "sensor": args.sensor_id}
    if args.skeletons:
        if len(args.skeletons) != 2:
            raise CliError("--skeletons takes two recordings: the reference sensor's and the other's")
        tracks = [load_tracks([path])[0] for path in args.skeletons]
        pos_a, st_a, pos_b, st_b = pair_frames(*tracks)
        if len(pos_a) == 0:
            raise CliError("the two skeleton recordings share no simultaneous frames with a body")
        t = mm.calibrate_from_skeletons(pos_a, st_a, pos_b, st_b, inlier_threshold=args.inlier_threshold)
        report.update(method="skeletons", frames=int(len(pos_a)), correspondences=int(len(t.inliers)),
                      used=int(t.num_inliers), rms_m=float(t.rms))
        warnings = []
        if t.rms > 0.06:
            warnings.append(f"the residual ({t.rms * 100:.1f} cm) is larger than Kinect noise explains")
        if t.num_inliers < 0.5 * len(t.inliers):
            warnings.append(f"only {t.num_inliers} of {len(t.inliers)} correspondences agree")
        floor_world = None
    else:
        if not (args.reference_cloud and args.sensor_cloud):
            raise CliError("give --reference-cloud and --sensor-cloud (point clouds), or --skeletons A B")
        ref, sen = mm.read_point_cloud(args.reference_cloud), mm.read_point_cloud(args.sensor_cloud)
        init = None
        if args.pairs:
            ref_points, sen_points = read_pairs(args.pairs)
            init = mm.rigid_transform(sen_points, ref_points)
            report["pairs"] = {"count": int(len(ref_points)), "rms_m": float(init.rms)}
        result = mm.icp(sen, ref, init=init, method=args.method, voxel_size=args.voxel_size,
                        max_correspondence_distance=args.max_distance, min_fitness=args.min_fitness)
        t = result.T_target_source
        report.update(method=f"icp {args.method}", fitness=result.fitness, rmse_m=result.rmse,
                      iterations=result.iterations)
        warnings = []
        if result.fitness < 0.5:
            warnings.append(f"only {result.fitness:.0%} of the sensor's points found a match: check the overlap")
        if init is not None:
            moved = np.linalg.norm((init.inverse() @ t).translation)
            if moved > 0.2:
                warnings.append(f"ICP moved {moved:.2f} m away from the picked pairs' fit: check the pairs")
        floor_world = None
        if args.floor:
            normal, offset, inliers = mm.find_floor(ref)
            floor_world = mm.floor_aligned_world(normal, offset)
            report["floor"] = {"sensor_height_m": float(offset), "inliers": int(inliers)}
    rig = update_rig(args.out, args.reference_id, args.sensor_id, t, floor_world)
    angle = float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1))))
    report.update(rig=args.out, world=rig.world, rotation_deg=angle, translation_m=t.translation.tolist(),
                  warnings=warnings)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        quality = (f"fitness {report['fitness']:.2f}, inlier RMSE {report['rmse_m'] * 1000:.1f} mm"
                   if "fitness" in report else
                   f"{report['used']} of {report['correspondences']} joint correspondences, RMS {report['rms_m'] * 100:.1f} cm")
        print(f"sensor {args.sensor_id} in sensor {args.reference_id}'s frame: rotated {angle:.1f} deg, "
              f"moved {np.linalg.norm(t.translation):.3f} m ({quality})")
        print(f"rig written to {args.out} (world: {rig.world})")
        for w in warnings:
            print(f"warning: the calibration looks wrong: {w}", file=sys.stderr)
    return 0


def cmd_evaluate(args) -> int:
    existing(source=args.source, profile=args.profile, rig=args.rig)
    path = Path(args.source)
    if path.suffix.lower() == ".npz":  # a scene: every method and each sensor against the truth
        scene = load_scene(path)
        model = model_of(scene)
        profile = (mm.BodyProfile.load(args.profile, model) if args.profile else
                   mm.BodyProfile.measure(scene["standing_positions"].astype(np.float64), scene["standing_states"], model)
                   if "standing_positions" in scene else None)
        rows = evaluate.compare_methods(scene["positions"].astype(np.float64), scene["states"], model, profile,
                                        truth=scene.get("truth"), fps=args.fps,
                                        sensor_positions=scene.get("sensor_positions"))
        report = {"source": str(path), "ground_truth": "truth" in scene, "methods": rows}
    else:  # a recording: no ground truth; bone lengths against the profile, fused and per sensor
        if not args.profile:
            raise CliError("evaluating a recording needs --profile FILE (there is no ground truth in it)")
        model = mm.kinect_v2()
        profile = mm.BodyProfile.load(args.profile, model)
        rec = mm.read_recording(path)
        if rec.damage:
            print(f"warning: {path}: {rec.damage}; evaluating the {len(rec.frames)} whole records", file=sys.stderr)
        rows = {}
        for sensor in sorted(set(rec.sensor_ids.tolist())):
            _, _, positions, _ = rec.stack(sensor)
            name = "fused" if sensor == mm.FUSED_SENSOR_ID else f"sensor {sensor}"
            bones = evaluate.bone_error_mm(positions[:, 0], model, profile, per_bone=True)
            legs = [bones[b] for b in evaluate.LEG_BONES]
            rows[name] = {"frames": int(len(positions)),
                          "bone_error_mm": float(np.nanmean([m for m, _ in bones.values()])),
                          "leg_bone_error_mm": float(np.nanmean([m for m, _ in legs])),
                          "leg_bone_spread_mm": float(np.nanmean([sd for _, sd in legs])),
                          "jitter_mm_s2": evaluate.jitter_mm_s2(positions[:, 0], args.fps)}
        report = {"source": str(path), "ground_truth": False, "methods": rows}
        if args.rig:  # how far the sensors' views of the fused person lie apart
            views, view_states, sensors = evaluate.recording_views(rec, mm.Rig.load(args.rig))
            report["disagreement_mm"] = evaluate.disagreement_mm(views, view_states)
            report["disagreement_sensors"] = sensors
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    keys = [k for k in ("mpjpe_mm", "leg_bone_error_mm", "bone_error_mm", "leg_bone_spread_mm", "jitter_mm_s2",
                        "tracked_fraction", "frames") if any(k in r for r in rows.values())]
    print(f"{report['source']}: " + ("against the ground truth" if report["ground_truth"] else "no ground truth"))
    print(f"{'':<14}" + "".join(f"{k:>20}" for k in keys))
    for name, row in rows.items():
        print(f"{name:<14}" + "".join(f"{row[k]:>20.2f}" if k in row else f"{'-':>20}" for k in keys))
    if "disagreement_mm" in report:
        print(f"cross-sensor disagreement (sensors {', '.join(map(str, report['disagreement_sensors']))}): "
              f"{report['disagreement_mm']:.1f} mm")
    return 0


def cmd_demo(args) -> int:
    from . import demo

    result = demo.run(args.clip, args.sensors, args.seed, args.out, quiet=args.json, speed=args.speed,
                      frames=args.frames, profile_from=args.profile_from)
    if args.json:
        demo.print_table(result, sys.stderr)
        print(json.dumps({k: result[k] for k in ("methods", "frames", "runtime_s", "outputs")}, indent=2))
    else:
        demo.print_table(result)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mvmocap",
        description="Multi-view motion capture: fuse several depth sensors' skeletons joint by joint.",
        epilog="Example: mvmocap fuse   (fuses the bundled sample scene with every method)")
    parser.add_argument("--version", action="version", version=f"mvmocap {mm.__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)

    fuse = sub.add_parser(
        "fuse", help="fuse a recorded multi-sensor scene with each method and compare them",
        description="Fuses every frame of a scene (.npz: positions (F,K,N,3) world-frame metres, states (F,K,N); "
                    "optional truth (F,N,3), standing_positions/standing_states for the body profile, "
                    "sensor_positions (K,3), model) and prints, per method, MPJPE against the truth and the "
                    "bone-length error against the profile.",
        epilog="Example: mvmocap fuse --methods state,physical --json",
        formatter_class=Formatter)
    fuse.add_argument("scene", nargs="?", help="scene .npz (default: the bundled sample scene)")
    fuse.add_argument("--methods", default="all", help="comma-separated fusion methods, or 'all'")
    fuse.add_argument("--profile", help="body profile JSON (default: measured from the scene's standing phase)")
    fuse.add_argument("--save", metavar="FILE.npz", help="write the fused skeletons here")
    fuse.add_argument("--json", action="store_true", help="print the result as JSON")
    fuse.set_defaults(func=cmd_fuse)

    prof = sub.add_parser(
        "profile", help="measure a body profile (bone lengths) from frames of one sensor",
        description="Measures each bone's length as the median over frames in which both its joints are Tracked.",
        epilog="Example: mvmocap profile scene.npz --out me.profile.json",
        formatter_class=Formatter)
    prof.add_argument("scene", help="scene .npz")
    prof.add_argument("--sensor", help="use this sensor's frames, or 'all': every sensor's, pooled (bone lengths "
                                       "need no calibration); default: the standing phase")
    prof.add_argument("--min-frames", type=int, default=10, help="Tracked frames required per bone")
    prof.add_argument("--out", required=True, help="profile JSON to write")
    prof.set_defaults(func=cmd_profile)

    serve = sub.add_parser(
        "serve", add_help=False, help="run the native fusion server (mvmocap-server) with these options",
        description="Runs mvmocap-server with the options given; `mvmocap serve --help` lists them.")
    serve.add_argument("server_args", nargs=argparse.REMAINDER)
    serve.set_defaults(func=cmd_serve)

    rep = sub.add_parser(
        "replay", help="stream recorded skeletons to a server as one client per sensor",
        description="Streams skeleton files to a server in real time (or scaled by --speed), one UDP client "
                    "per sensor: mvmocap recordings (.rec; every sensor in it), NTU RGB+D .skeleton files (one "
                    "sensor each, numbered by their camera Cxxx) and CSV (sensor_id,timestamp_us,body_id, then "
                    "<joint>_x,_y,_z,_state per joint).",
        epilog="Example: mvmocap replay S001C001P001R001A001.skeleton S001C002P001R001A001.skeleton --to 127.0.0.1:9750",
        formatter_class=Formatter)
    rep.add_argument("files", nargs="+", help="recordings, .skeleton or .csv files")
    rep.add_argument("--to", default="127.0.0.1:9750", help="the server, HOST:PORT")
    rep.add_argument("--speed", type=float, default=1.0, help="x real time")
    rep.add_argument("--loop", type=int, default=1, help="play it this many times")
    rep.add_argument("--keep-timestamps", action="store_true", help="send the recorded timestamps, not this clock's")
    rep.add_argument("--model", default="kinect_v2", help="skeleton model of CSV files (name or JSON file)")
    rep.add_argument("--keys", help="key file (mvmocap keys): sign each sensor's datagrams with its key")
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    rep.set_defaults(func=cmd_replay)

    keys = sub.add_parser(
        "keys", help="make a key file of random per-sensor keys for authenticated datagrams",
        description="Writes a key file (one line '<sensor id> <key as hex>', mode 0600) with a new random "
                    "HMAC-SHA256 key for each sensor. Give the same file to `mvmocap-server --keys` and each "
                    "sensor PC its own line (mm.SensorClient(..., key=...), `mvmocap replay --keys`).",
        epilog="Example: mvmocap keys --sensors 0 1 2 --out keys.txt",
        formatter_class=Formatter)
    keys.add_argument("--sensors", type=int, nargs="+", required=True, help="sensor ids")
    keys.add_argument("--out", required=True, help="the key file to write")
    keys.add_argument("--bytes", type=int, default=32, help="key size (16..64)")
    keys.add_argument("--force", action="store_true", help="replace an existing key file")
    keys.set_defaults(func=cmd_keys)

    exp = sub.add_parser(
        "export", help="write a recording's fused motion as CSV, TRC (OpenSim), C3D or BVH",
        description="One person's fused frames of a recording (mvmocap-server --record) as a file for other tools: "
                    "csv (frame, time_s, per joint x y z state confidence; metres), trc (OpenSim markers, mm, Y up), c3d "
                    "(virtual markers at the joints, mm, Z up) or bvh (an animated skeleton, cm, Y up, bone lengths from --profile "
                    "or the recording's medians). Written whole or not at all.",
        epilog="Example: mvmocap export mvmocap-demo/demo.rec --format trc --out walk.trc",
        formatter_class=Formatter)
    exp.add_argument("recording", help="a recording with fused frames")
    exp.add_argument("--format", choices=("csv", "trc", "c3d", "bvh"), help="default: from the --out extension")
    exp.add_argument("--profile", help="body profile JSON: the BVH skeleton's bone lengths")
    exp.add_argument("--out", required=True, help="the file to write")
    exp.add_argument("--body", type=int, help="the fused body (track) id; default: the one in the most frames")
    exp.set_defaults(func=cmd_export)

    pic = sub.add_parser(
        "picture", help="a PNG of chosen frames of a recording: every sensor's view and the fused skeleton",
        description="Draws fused frames of a recording side by side (matplotlib, for reports): each sensor's view of "
                    "the person in the world frame in its own colour (grouped by capture time as the server does), "
                    "the fused skeleton in black, the sensors' positions and view directions from the rig. Solid "
                    "bones: Tracked; faint: Inferred.",
        epilog="Example: mvmocap picture mvmocap-demo/demo.rec --rig mvmocap-demo/rig.json --frames 0 60 -1 "
               "--out frames.png",
        formatter_class=Formatter)
    pic.add_argument("recording", help="a recording with sensor and fused frames")
    pic.add_argument("--rig", required=True, help="the recording's rig")
    pic.add_argument("--frames", type=int, nargs="+", default=[0, -1], help="fused frame indices (negative: from the end)")
    pic.add_argument("--out", required=True, help="the PNG to write")
    pic.set_defaults(func=cmd_picture)

    view = sub.add_parser(
        "view", help="a recording or a running server in Rerun: every sensor's view and the fused skeletons",
        description="Shows a recording, or live what a running server sends (--listen), in Rerun (rerun-sdk): each "
                    "sensor's view in the world frame in its own colour (joint size by tracking state), the fused "
                    "skeletons (joint colour by fused confidence, red to green), the sensors' poses and view "
                    "directions from the rig; time lines `time` and `frame` for play, pause and scrub. Opens "
                    "Rerun's native viewer where there is a display; --save writes an .rrd (open it with "
                    "`rerun FILE`); --web serves Rerun's web viewer. Live: start the server with "
                    "--output udp://HOST:PORT (fused frames) and, for the sensors' views, --raw-output "
                    "udp://HOST:PORT, both to the address given to --listen.",
        epilog="Examples:\n  mvmocap view mvmocap-demo/demo.rec --rig mvmocap-demo/rig.json --save demo.rrd\n"
               "  mvmocap-server --rig rig.json --output udp://127.0.0.1:9760 --raw-output udp://127.0.0.1:9760 &\n"
               "  mvmocap view --listen 127.0.0.1:9760 --rig rig.json --web",
        formatter_class=Formatter)
    view.add_argument("recording", nargs="?", help="a recording with sensor and fused frames")
    view.add_argument("--listen", metavar="HOST:PORT", help="live: receive a running server's --output/--raw-output here")
    view.add_argument("--rig", help="the rig (needed for a recording; live, without it sensors' frames are the world)")
    view.add_argument("--save", metavar="OUT.rrd", help="write a Rerun recording file")
    view.add_argument("--web", action="store_true", help="serve Rerun's web viewer until Ctrl-C")
    view.add_argument("--frames", type=int, help="live: stop after this many fused frames")
    view.add_argument("--seconds", type=float, help="live: stop after this long")
    view.add_argument("--port", type=int, default=9090, help="the web viewer's HTTP port")
    view.add_argument("--grpc-port", type=int, default=9876, help="the port the web viewer gets the data from")
    view.set_defaults(func=cmd_view)

    ev = sub.add_parser(
        "evaluate", help="measure fusion against ground truth (a scene) or without it (a recording)",
        description="A scene (.npz, as for `mvmocap fuse`): every fusion method and each sensor alone against its "
                    "truth: MPJPE, leg and all-bone length error against the profile, jitter. A recording (.rec): "
                    "no ground truth, so the fused body's and each sensor's bone lengths against --profile (mean "
                    "error and spread over time) and jitter.",
        epilog="Example: mvmocap evaluate mvmocap-demo/demo.rec --profile mvmocap-demo/profile.json --json",
        formatter_class=Formatter)
    ev.add_argument("source", help="a scene .npz or a recording")
    ev.add_argument("--profile", help="body profile JSON (a scene's standing phase otherwise)")
    ev.add_argument("--fps", type=float, default=30.0, help="frame rate, for the jitter")
    ev.add_argument("--rig", help="a recording's rig: also the cross-sensor disagreement (mm) of the sensors' "
                                  "views of the fused person")
    ev.add_argument("--json", action="store_true", help="print the result as JSON")
    ev.set_defaults(func=cmd_evaluate)

    dem = sub.add_parser(
        "demo", help="the whole system on a bundled mocap clip: virtual sensors, calibration, server, comparison",
        description="Builds a scene of virtual Kinect v2 sensors around a CMU motion capture clip (a table hides "
                    "the legs from one of them), measures the body profile from the standing start, calibrates "
                    "the sensors from their skeletons, starts the native server, streams the sensors to it over "
                    "UDP on 127.0.0.1, and compares every fusion method and each sensor alone with the truth. "
                    "Writes the rig, the profile, the recording, the plots and result.json into --out.",
        epilog="Example: mvmocap demo --sensors 4 --seed 2 --out demo-out",
        formatter_class=Formatter)
    dem.add_argument("--clip", help="a CMU BVH clip (default: the bundled walk, cmu_131_01)")
    dem.add_argument("--sensors", type=int, default=3, help="virtual sensors")
    dem.add_argument("--seed", type=int, default=0, help="for the sensors' noise, failures and clocks")
    dem.add_argument("--out", default="mvmocap-demo", help="output folder")
    dem.add_argument("--speed", type=float, default=1.0, help="streaming speed, x real time")
    dem.add_argument("--frames", type=int, help="use only the clip's first N frames (30 Hz)")
    dem.add_argument("--profile-from", choices=["one", "all"], default="one",
                     help="measure the profile from the standing start as sensor 0 sees it (the paper's way) "
                          "or as every sensor does, their frames pooled")
    dem.add_argument("--json", action="store_true", help="print one JSON object (the table goes to stderr)")
    dem.set_defaults(func=cmd_demo)

    cap = sub.add_parser(
        "capture", help="a point cloud from a depth sensor (OpenNI2), an .oni recording or a depth image",
        description="Reads depth frames from an OpenNI2 device (a sensor's URI, an .oni recording's path, or "
                    "Dummy, OpenNI2's test device), combines them by per-pixel median and writes the cloud "
                    "(metres, in the sensor's camera space); or converts a 16-bit depth image (PNG/TIFF, mm).",
        epilog="Example: mvmocap capture --device Dummy --intrinsics 365.5,365.5,160,120 --frames 30 --out view.pcd",
        formatter_class=Formatter)
    cap.add_argument("--device", help="OpenNI2 device URI, .oni file or Dummy")
    cap.add_argument("--depth-image", help="a 16-bit depth image in millimetres instead of a device")
    cap.add_argument("--intrinsics", help="fx,fy,cx,cy in pixels (default: from the device's field of view)")
    cap.add_argument("--frames", type=int, default=30, help="frames to read")
    cap.add_argument("--no-median", action="store_true", help="keep the last frame instead of the median")
    cap.add_argument("--min-depth", type=float, default=0.5, help="metres")
    cap.add_argument("--max-depth", type=float, default=4.5, help="metres")
    cap.add_argument("--convention", default="kinect", choices=["kinect", "optical"],
                     help="axes: kinect (x left, y up, like the skeletons) or optical (x right, y down)")
    cap.add_argument("--record", help="also record the frames read to this .oni file")
    cap.add_argument("--out", help="the cloud, .pcd or .ply")
    cap.add_argument("--list", action="store_true", help="list the OpenNI2 devices and exit")
    cap.add_argument("--json", action="store_true", help="print what was done as JSON")
    cap.set_defaults(func=cmd_capture)

    cal = sub.add_parser(
        "calibrate", help="a sensor's pose in the rig: point clouds (+ picked pairs) refined by ICP, or skeletons",
        description="Puts a sensor into the rig file (created if missing): from its cloud and the reference "
                    "sensor's, starting from hand-picked point pairs when given, refined by PCL ICP; or, with "
                    "--skeletons, from two recordings of the same person seen by both. Reports the residuals "
                    "and the fitness and warns when the result looks wrong; refuses when ICP cannot be trusted.",
        epilog="Example: mvmocap calibrate --reference-cloud s0.pcd --sensor-cloud s1.pcd --pairs pairs.json "
               "--sensor-id 1 --out rig.json",
        formatter_class=Formatter)
    cal.add_argument("--reference-cloud", help="the reference sensor's cloud (.pcd/.ply)")
    cal.add_argument("--sensor-cloud", help="the other sensor's cloud")
    cal.add_argument("--pairs", help="picked corresponding points (JSON or CSV, see docs/calibration.md)")
    cal.add_argument("--skeletons", nargs="+", metavar="RECORDING",
                     help="two skeleton recordings (.rec/.skeleton/.csv): the reference sensor's, then the other's")
    cal.add_argument("--reference-id", type=int, default=0, help="the reference sensor's id")
    cal.add_argument("--sensor-id", type=int, default=1, help="the calibrated sensor's id")
    cal.add_argument("--method", default="point_to_plane", choices=["point_to_plane", "point_to_point"])
    cal.add_argument("--voxel-size", type=float, default=0.01, help="metres")
    cal.add_argument("--max-distance", type=float, default=0.5, help="coarsest correspondence distance, metres")
    cal.add_argument("--min-fitness", type=float, default=0.3, help="refuse below this fitness")
    cal.add_argument("--inlier-threshold", type=float, default=0.08, help="skeletons: RANSAC threshold, metres")
    cal.add_argument("--floor", action="store_true", help="floor-aligned world (Y up, origin on the floor)")
    cal.add_argument("--out", required=True, help="the rig file to write or update")
    cal.add_argument("--json", action="store_true", help="print the report as JSON")
    cal.set_defaults(func=cmd_calibrate)
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["serve"]:  # everything after it, --help included, is the server's
        try:
            return cmd_serve(argparse.Namespace(server_args=argv[1:]))
        except (CliError, ValueError, OSError, RuntimeError, MissingExtra) as exc:
            print(f"mvmocap serve: error: {exc}", file=sys.stderr)
            return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"mvmocap {args.command}: interrupted", file=sys.stderr)
        return 130
    except (CliError, ValueError, OSError, RuntimeError, MissingExtra) as exc:
        if args.debug:
            raise
        print(f"mvmocap {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
