"""mvmocap stats: what the sensors of real takes do wrong (mvmocap.analysis.stats), printed or as JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.analysis import stats
from mvmocap.io.ntu import parse_name
from mvmocap.workflows import batch

from .common import CliError, add_command, existing


def add_to(sub) -> None:
    p = add_command(sub, "stats", help="error statistics of real sensors from recordings or NTU takes",
                    description="Measures what the sensors of each take do wrong: per joint the spread between "
                                "views against distance and against the body's facing to the sensor, bone-length "
                                "spread per bone and tracking state, how often and how long joints are Inferred or "
                                "NotTracked, the jitter of hands, ankles and feet, and how often a view swaps left "
                                "and right. The between-view figures need two sensors or more and a rig: --rig, a "
                                "recording's rig beside it (<name>.rig.json or rig.json), else the take is "
                                "calibrated on its own skeletons (and says so). NTU files are grouped into takes "
                                "by name (the files that differ only in the camera).",
                    example="mvmocap stats ../shared/data/kinect/ntu-3view\n"
                            "mvmocap stats session.rec --rig rig.json --json stats.json")
    p.add_argument("inputs", nargs="+", help="NTU .skeleton files, .rec recordings, or folders of them")
    p.add_argument("--rig", help="the sensors' rig, for every take (default: beside a recording, or the take's own "
                                 "skeletons)")
    p.add_argument("--json", metavar="FILE", help="also write every take's statistics and the pooled ones as JSON")
    p.set_defaults(run=run)


def takes_of(inputs) -> list[batch.Sample]:
    """The takes named by files and folders: NTU files grouped by sample name, one a recording."""
    files: list[Path] = []
    for raw in inputs:
        path = Path(raw)
        if path.is_dir():
            found = sorted(path.rglob("*.skeleton")) + sorted(path.rglob("*.rec"))
            if not found:
                raise CliError(f"{path}: no .skeleton or .rec files in it")
            files += found
        elif path.is_file():
            files.append(path)
        else:
            raise CliError(f"not found: {path}")
    takes: dict[str, batch.Sample] = {}
    for path in files:
        suffix = path.suffix.lower()
        if suffix == ".rec":
            rig = batch.rig_beside(path)
            takes[str(path)] = batch.Sample(path.stem, path.parent.name, {0: str(path)}, rig=str(rig) if rig else None)
        elif suffix == ".skeleton":
            n = parse_name(path)
            name = n.sample if n else path.stem
            take = takes.setdefault(name, batch.Sample(name, f"S{n.setup:03d}" if n else "", {}))
            camera = n.camera if n else 0
            if camera in take.files:
                raise CliError(f"camera C{camera:03d} of {name} twice: {take.files[camera]} and {path}")
            take.files[camera] = str(path)
        else:
            raise CliError(f"{path}: not an NTU .skeleton file or a .rec recording")
    return list(takes.values())


def _plain(value):
    """JSON-ready: arrays left out, NaN as null."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if not k.startswith("_")}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def run(args) -> int:
    existing(rig=args.rig)
    rig = mm.Rig.load(args.rig).poses if args.rig else None
    model = mm.kinect_v2()
    results, names = [], []
    for take in takes_of(args.inputs):
        tracks, take_model = batch.read_tracks(take)
        if take_model.num_joints != model.num_joints:
            model = take_model
        poses = rig if rig is not None else (mm.Rig.load(take.rig).poses if take.rig else None)
        try:
            result = stats.of_take(tracks, poses, model)
        except ValueError as exc:
            raise CliError(f"{take.name}: {exc}") from None
        calibrated = {"itself": "calibrated on its own skeletons", "rig": "in its rig"}.get(result["calibrated"],
                                                                                                   "one sensor")
        print(stats.format_stats(result, model, title=f"== {take.name} ({calibrated})"))
        print()
        results.append(result)
        names.append(take.name)
    pooled = stats.pool(results, model) if len(results) > 1 else None
    if pooled is not None:
        print(stats.format_stats(pooled, model, title=f"== all {len(results)} takes pooled"))
    if args.json:
        doc = {"takes": dict(zip(names, (_plain(r) for r in results)))}
        if pooled is not None:
            doc["pooled"] = _plain(pooled)
        doc["summary"] = _plain(stats.summary(pooled or results[0]))
        Path(args.json).write_text(json.dumps(doc, indent=1))
        print(f"-> {args.json}")
    return 0
