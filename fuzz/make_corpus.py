"""Writes the seed corpus (fuzz/corpus/<target>/) from the real encoders and writers, so that the
fuzzers start from valid inputs of every kind. Run from the repository root with mvmocap installed:
    python fuzz/make_corpus.py
"""

import json
import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.sim import poses as synthetic

ROOT = Path(__file__).resolve().parent / "corpus"
KEY = bytes([0x42]) * 32  # fuzz_common.hpp's key


def put(target: str, name: str, data: bytes) -> None:
    folder = ROOT / target
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(data)


def datagrams() -> dict[str, bytes]:
    walk = synthetic.walking(4) + [0.0, 0.0, 2.5]
    states = np.full((1, 25), 2, np.uint8)
    states[0, 3], states[0, 20] = 1, 0
    two = np.stack([walk[0], walk[1] + [2.0, 0, 0]])
    return {
        "one_body": mm.encode_frame(0, 1, 1_000_000, walk[0][None], states),
        "signed": mm.encode_frame(1, 2, 1_033_333, walk[1][None], states, key=KEY),
        "confidence": mm.encode_frame(2, 3, 1_066_666, walk[2][None], states, confidence=np.full((1, 25), 0.5)),
        "two_bodies": mm.encode_frame(3, 4, 1_100_000, two, np.repeat(states, 2, 0), body_ids=[7, 2**63]),
        "no_bodies": mm.encode_frame(0, 5, 1_133_333, np.zeros((0, 25, 3)), np.zeros((0, 25), np.uint8)),
        "azure": mm.encode_frame(0, 6, 1_166_666, np.zeros((1, 32, 3)), np.full((1, 32), 2, np.uint8)),
        "v2_aged": mm.encode_frame(4, 7, 1_200_000, walk[3][None], states, age_us=250_000, key=KEY),
        "v1_one_body": mm.encode_frame(0, 8, 1_233_333, walk[0][None], states, version=1),
    }


def main() -> None:
    shutil.rmtree(ROOT, ignore_errors=True)
    grams = datagrams()
    for name, data in grams.items():
        put("datagram", name, data)
    # The server target: a 1-byte mode, then (u16 length, u16 delay/16 us, datagram) records.
    def stream(items, mode):
        out = bytes([mode])
        for data, delay_us in items:
            out += struct.pack("<HH", len(data), delay_us // 16) + data
        return out
    walk = synthetic.walking(6) + [0.0, 0.0, 2.5]
    st = np.full((1, 25), 2, np.uint8)
    plain = [(mm.encode_frame(s, f, 1_000_000 + f * 33_333, walk[f][None] + 0.01 * s, st), 11_000)
             for f in range(6) for s in range(3)]
    signed = [(mm.encode_frame(s, f, 1_000_000 + f * 33_333, walk[f][None], st, key=KEY), 11_000)
              for f in range(6) for s in range(2)]
    put("server", "three_sensors", stream(plain, 0))
    put("server", "signed", stream(signed, 1))
    put("server", "mixed", stream([(grams["two_bodies"], 5000), (grams["confidence"], 40_000)], 0))

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        poses = {0: mm.Transform(), 1: mm.Transform(np.eye(3), [1.0, 0.0, 2.0])}
        mm.Rig(poses, reference=0).save(str(tmp / "rig.json"))
        put("rig", "two_sensors", (tmp / "rig.json").read_bytes())
        mm.Rig(poses, world="floor", reference=0, sources={1: "10.0.0.5:9000"}).save(str(tmp / "rig2.json"))
        put("rig", "floor_sources", (tmp / "rig2.json").read_bytes())

        model = mm.kinect_v2()
        frames = synthetic.walking(30)
        profile = mm.BodyProfile.measure(frames, np.full((30, 25), 2, np.uint8), model)
        profile.save(str(tmp / "profile.json"))
        put("profile", "measured", (tmp / "profile.json").read_bytes())

        mm.write_key_file(str(tmp / "keys.txt"), {0: KEY, 1: mm.generate_key(), 12: mm.generate_key(16)})
        put("keys", "three", (tmp / "keys.txt").read_bytes())

        with mm.RecordingWriter(str(tmp / "r.rec")) as w:
            for i, (data, _) in enumerate(plain[:6]):
                w.append(data, 1_700_000_000_000_000 + i)
        put("recording", "six_frames", (tmp / "r.rec").read_bytes())
        put("recording", "cut", (tmp / "r.rec").read_bytes()[:-7])

    models = Path(__file__).resolve().parent.parent / "cpp" / "models"
    for f in models.glob("*.json"):
        put("model", f.stem, f.read_bytes())
    for name, config in {
        "basic": {"listen": "127.0.0.1:0", "method": "physical", "output": ["udp://127.0.0.1:9760"]},
        "all": {"sync_window": 10, "max_wait": 25, "sensor_timeout": 2, "association_distance": 0.4,
                "max_sensors": 8, "spin": True, "stats_interval": 1, "stats_format": "json", "keys": "keys.txt",
                "rig": "rig.json", "record": "out.rec", "model": "azure_kinect"},
    }.items():
        put("config", name, json.dumps(config).encode())


if __name__ == "__main__":
    main()
