"""The embeddable C sender (cpp/include/mvmocap/sender.h), built from its source by the tests with
the system's C compiler: its datagrams byte for byte against mm.encode_frame and decoded by
mm.decode_frame, tags checked with Python's hmac, every error code; the example program streaming
to the real mvmocap-server on 127.0.0.1; and the same cross-compiled for Windows with Debian's
mingw-w64 and run under wine (each skipped, with the reason, where the tool is absent)."""

import ctypes
import hashlib
import hmac
import os
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm

from conftest import needs, running_server, skip_unless

ROOT = Path(__file__).resolve().parents[2]
SOURCES = sorted((ROOT / "cpp" / "src" / "sender").glob("*.c"))
EXAMPLE = ROOT / "examples" / "sender_c" / "send_body.c"
CC = shutil.which("cc") or shutil.which("gcc")
MINGW = shutil.which("x86_64-w64-mingw32-gcc")
WINE = shutil.which("wine") or shutil.which("wine64")
FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", f"-I{ROOT / 'cpp' / 'include'}"]

needs_cc = needs(CC is not None, "needs a C compiler (cc or gcc)")


def build(compiler, out, *args):
    done = subprocess.run([compiler, *FLAGS, *map(str, args), "-o", str(out)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    skip_unless(CC is not None, "needs a C compiler (cc or gcc)")
    so = build(CC, tmp_path_factory.mktemp("sender") / "libmvmocap_sender.so", "-shared", "-fPIC",
               "-fvisibility=hidden", *SOURCES, "-lm")
    c = ctypes.CDLL(str(so))
    c.mvm_encode.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_size_t), ctypes.c_uint16,
                             ctypes.c_uint32, ctypes.c_int64, ctypes.c_uint32, ctypes.c_uint32, ctypes.c_void_p,
                             ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t]
    c.mvm_encode_aged.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_size_t), ctypes.c_uint16,
                                  ctypes.c_uint32, ctypes.c_int64, ctypes.c_uint32, ctypes.c_uint32, ctypes.c_uint32,
                                  ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                  ctypes.c_size_t]
    c.mvm_sender_send_aged.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_uint32, ctypes.c_uint32,
                                       ctypes.c_uint32, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                       ctypes.c_void_p]
    c.mvm_datagram_size.restype = ctypes.c_size_t
    c.mvm_datagram_size.argtypes = [ctypes.c_uint32, ctypes.c_uint32, ctypes.c_int, ctypes.c_int]
    c.mvm_strerror.restype = ctypes.c_char_p
    c.mvm_sender_open.argtypes = [ctypes.POINTER(ctypes.c_void_p), ctypes.c_char_p, ctypes.c_uint16, ctypes.c_uint16,
                                  ctypes.c_void_p, ctypes.c_size_t]
    c.mvm_sender_send.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_uint32, ctypes.c_uint32, ctypes.c_void_p,
                                  ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    c.mvm_sender_error.restype = ctypes.c_char_p
    c.mvm_sender_error.argtypes = [ctypes.c_void_p]
    c.mvm_sender_sequence.restype = ctypes.c_uint32
    c.mvm_sender_sequence.argtypes = [ctypes.c_void_p]
    c.mvm_sender_close.argtypes = [ctypes.c_void_p]
    c.mvm_read_key_file.argtypes = [ctypes.c_char_p, ctypes.c_uint16, ctypes.c_void_p, ctypes.POINTER(ctypes.c_size_t),
                                    ctypes.c_char_p, ctypes.c_size_t]
    return c


CODES = {"MVM_OK": 0, "MVM_EINVAL": 1, "MVM_ETOOBIG": 2, "MVM_EBUFFER": 3, "MVM_EKEY": 4, "MVM_ERESOLVE": 5,
         "MVM_ESOCKET": 6, "MVM_ESEND": 7, "MVM_ENOMEM": 8, "MVM_EFILE": 9}


def test_the_header_s_error_codes_are_the_documented_ones():
    header = (ROOT / "cpp" / "include" / "mvmocap" / "sender.h").read_text()
    for name, value in CODES.items():
        assert f"#define {name} {value} " in header or f"#define {name} {value}\n" in header, name


def encode(lib, sensor, seq, t, positions, states, ids=None, confidence=None, key=None, capacity=8192, age=None):
    """mvm_encode (version 1), or with an age mvm_encode_aged (version 2), through ctypes: (code, bytes)."""
    positions = np.ascontiguousarray(positions, np.float32)
    states = np.ascontiguousarray(states, np.uint8)
    b, n = states.shape
    buf = ctypes.create_string_buffer(capacity)
    size = ctypes.c_size_t(0)
    ids_arr = None if ids is None else np.ascontiguousarray(ids, np.uint64)
    conf = None if confidence is None else np.ascontiguousarray(confidence, np.float32)
    rest = (b, n, None if ids_arr is None else ids_arr.ctypes.data, positions.ctypes.data, states.ctypes.data,
            None if conf is None else conf.ctypes.data, key, 0 if key is None else len(key))
    if age is None:
        code = lib.mvm_encode(buf, capacity, ctypes.byref(size), sensor, seq, t, *rest)
    else:
        code = lib.mvm_encode_aged(buf, capacity, ctypes.byref(size), sensor, seq, t, age, *rest)
    return code, buf.raw[:size.value]


def frame(bodies=2, joints=25, seed=0):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-2, 2, (bodies, joints, 3)).astype(np.float32)
    states = rng.integers(0, 3, (bodies, joints)).astype(np.uint8)
    return positions, states


@pytest.mark.parametrize("age", [None, 0, 250_000, 2**32 - 1])
@pytest.mark.parametrize("confidence, key", [(False, None), (True, None), (False, bytes(range(32))),
                                             (True, b"k" * 16), (True, b"\x01" * 64)])
def test_datagrams_are_the_core_s_byte_for_byte(lib, confidence, key, age):
    """mvm_encode writes version 1 (no age); mvm_encode_aged version 2 with its age at send."""
    positions, states = frame()
    conf = np.linspace(0.0, 1.0, states.size).reshape(states.shape).astype(np.float32) if confidence else None
    ids = np.array([72057594037927936, 5], np.uint64)
    code, data = encode(lib, 3, 4_000_000_000, -123456789, positions, states, ids, conf, key, age=age)
    assert code == 0
    assert len(data) == lib.mvm_datagram_size(2, 25, int(confidence), int(key is not None)) + (0 if age is None else 4)
    version = {"version": 1} if age is None else {"version": 2, "age_us": age}
    assert data == mm.encode_frame(3, 4_000_000_000, -123456789, positions.astype(np.float64), states, ids,
                                   None if conf is None else conf.astype(np.float64), key=key, **version)
    decoded = mm.decode_frame(data, key=key)
    assert (decoded.version, decoded.age_us) == (version["version"], version.get("age_us", 0))
    assert decoded.sensor_id == 3 and decoded.sequence == 4_000_000_000 and decoded.timestamp_us == -123456789
    tracked = states > 0
    np.testing.assert_array_equal(decoded.positions[tracked], positions[tracked])
    np.testing.assert_array_equal(decoded.states, states)
    assert decoded.body_ids.tolist() == ids.tolist()
    assert zlib.crc32(data[:-4]) == int.from_bytes(data[-4:], "little")
    if key is not None:
        assert hmac.compare_digest(data[-36:-4], hmac.new(key, data[:-36], hashlib.sha256).digest())
        with pytest.raises(ValueError):
            mm.decode_frame(data, key=b"x" * 32)


def test_no_bodies_and_default_ids(lib):
    code, data = encode(lib, 0, 0, 0, np.zeros((0, 25, 3)), np.zeros((0, 25)))
    assert code == 0 and len(data) == 28 and mm.decode_frame(data).body_ids.size == 0
    positions, states = frame(3)
    _, data = encode(lib, 0, 0, 0, positions, states)
    assert mm.decode_frame(data).body_ids.tolist() == [0, 1, 2]


def test_every_error_code_of_the_encoder(lib):
    positions, states = frame(1)
    assert encode(lib, 1, 0, 0, positions, states, capacity=100)[0] == CODES["MVM_EBUFFER"]
    assert encode(lib, 65535, 0, 0, positions, states)[0] == CODES["MVM_EINVAL"]
    assert encode(lib, 1, 0, 2**61, positions, states)[0] == CODES["MVM_EINVAL"]
    assert encode(lib, 1, 0, 0, positions, states, key=b"short")[0] == CODES["MVM_EKEY"]
    assert encode(lib, 1, 0, 0, positions, states, key=b"k" * 65)[0] == CODES["MVM_EKEY"]
    bad = states.copy()
    bad[0, 4] = 3
    assert encode(lib, 1, 0, 0, positions, bad)[0] == CODES["MVM_EINVAL"]
    nan = positions.copy()
    nan[0, 2, 1] = np.nan
    tracked = np.full_like(states, 2)
    assert encode(lib, 1, 0, 0, nan, tracked)[0] == CODES["MVM_EINVAL"]
    tracked[0, 2] = 0  # NotTracked: its coordinates are ignored
    assert encode(lib, 1, 0, 0, nan, tracked)[0] == 0
    assert encode(lib, 1, 0, 0, positions, states, confidence=-np.ones(states.shape))[0] == CODES["MVM_EINVAL"]
    big_p, big_s = frame(16, 64)
    assert encode(lib, 1, 0, 0, big_p, big_s, confidence=np.ones(big_s.shape))[0] == CODES["MVM_ETOOBIG"]
    assert encode(lib, 1, 0, 0, frame(17)[0], frame(17)[1])[0] == CODES["MVM_EINVAL"]
    assert lib.mvm_strerror(CODES["MVM_EKEY"]) == b"a key has 16 to 64 bytes (0: unsigned)"


def test_the_sender_s_error_codes(lib):
    s = ctypes.c_void_p()
    assert lib.mvm_sender_open(ctypes.byref(s), b"no-such-host.invalid", 9750, 1, None, 0) == CODES["MVM_ERESOLVE"]
    assert b"does not resolve" in lib.mvm_sender_error(s)
    lib.mvm_sender_close(s)
    assert lib.mvm_sender_open(ctypes.byref(s), b"127.0.0.1", 9750, 65535, None, 0) == CODES["MVM_EINVAL"]
    assert lib.mvm_sender_open(ctypes.byref(s), b"127.0.0.1", 9750, 1, b"short", 5) == CODES["MVM_EKEY"]
    # A broadcast address without SO_BROADCAST: the system refuses to send.
    assert lib.mvm_sender_open(ctypes.byref(s), b"255.255.255.255", 9750, 1, None, 0) == 0
    positions, states = frame(1)
    p, st = np.ascontiguousarray(positions), np.ascontiguousarray(states)
    assert lib.mvm_sender_send(s, 0, 1, 25, None, p.ctypes.data, st.ctypes.data, None) == CODES["MVM_ESEND"]
    assert lib.mvm_sender_error(s).startswith(b"sendto:") and lib.mvm_sender_sequence(s) == 0
    lib.mvm_sender_close(s)


def test_the_sender_sends_version_1_and_with_an_age_version_2(lib):
    import socket
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5)
    s = ctypes.c_void_p()
    assert lib.mvm_sender_open(ctypes.byref(s), b"127.0.0.1", rx.getsockname()[1], 4, None, 0) == 0
    positions, states = frame(1)
    p, st = np.ascontiguousarray(positions), np.ascontiguousarray(states)
    assert lib.mvm_sender_send(s, 1000, 1, 25, None, p.ctypes.data, st.ctypes.data, None) == 0
    assert lib.mvm_sender_send_aged(s, 2000, 250_000, 1, 25, None, p.ctypes.data, st.ctypes.data, None) == 0
    first, second = mm.decode_frame(rx.recv(9000)), mm.decode_frame(rx.recv(9000))
    assert (first.version, first.age_us, first.sequence) == (1, 0, 0)
    assert (second.version, second.age_us, second.sequence, second.timestamp_us) == (2, 250_000, 1, 2000)
    assert lib.mvm_sender_sequence(s) == 2
    lib.mvm_sender_close(s)
    rx.close()


def test_no_socket_left_gives_its_error_code(tmp_path, lib):
    """With no file descriptor left (RLIMIT_NOFILE), the socket cannot be made: MVM_ESOCKET."""
    script = ("import ctypes, resource\n"
              f"lib = ctypes.CDLL({lib._name!r})\n"
              "lib.mvm_sender_error.restype = ctypes.c_char_p\n"
              "s = ctypes.c_void_p()\n"
              "resource.setrlimit(resource.RLIMIT_NOFILE, (3, 3))\n"
              "code = lib.mvm_sender_open(ctypes.byref(s), b'127.0.0.1', 9750, 1, None, 0)\n"
              "print(code, lib.mvm_sender_error(s).decode())\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    code, message = done.stdout.split(" ", 1)
    assert int(code) == CODES["MVM_ESOCKET"] and message.startswith("socket:")


def read_key(lib, path, sensor):
    """mvm_read_key_file through ctypes: (code, key bytes, error text)."""
    key, size, error = ctypes.create_string_buffer(64), ctypes.c_size_t(0), ctypes.create_string_buffer(512)
    code = lib.mvm_read_key_file(str(path).encode(), sensor, key, ctypes.byref(size), error, len(error))
    return code, key.raw[:size.value], error.value.decode()


@pytest.mark.parametrize("line, message", [
    ("3", "line 3: expected '<sensor id> <key as hex>'"),
    ("x " + "ab" * 16, "line 3: sensor id 'x' is not an integer 0..65534"),
    ("70000 " + "ab" * 16, "line 3: sensor id '70000' is not an integer 0..65534"),
    ("0 " + "cd" * 16, "line 3: sensor 0 has a key already"),
    ("3 " + "ab" * 15, "line 3: sensor 3: 30 hex digits (a key is 32 to 128, an even number)"),
    ("3 " + "zz" * 16, "line 3: sensor 3: 'z' is not a hex digit"),
    ("3 " + "ab" * 16 + " more", "line 3: expected '<sensor id> <key as hex>'"),
])
def test_the_key_file_reader_takes_what_the_server_takes(tmp_path, lib, line, message):
    keys = {0: bytes(range(32)), 7: bytes(range(100, 164))}
    mm.write_key_file(str(tmp_path / "keys.txt"), keys)  # as `mvmocap keys` writes them
    for sensor, key in keys.items():
        assert read_key(lib, tmp_path / "keys.txt", sensor) == (CODES["MVM_OK"], key, "")
    code, _, error = read_key(lib, tmp_path / "keys.txt", 3)
    assert code == CODES["MVM_EKEY"] and error.endswith("has no key for sensor 3")
    assert read_key(lib, tmp_path / "none.txt", 0)[0] == CODES["MVM_EFILE"]
    # A bad line: refused, naming it, as the server's reader (mm.read_key_file) refuses it.
    head = (tmp_path / "keys.txt").read_text().splitlines()[:2]  # its comment and sensor 0's line
    (tmp_path / "bad.txt").write_text("\n".join([*head, line, "# a comment", ""]))
    code, _, error = read_key(lib, tmp_path / "bad.txt", 0)
    assert code == CODES["MVM_EKEY"] and message in error, error
    with pytest.raises((OSError, ValueError)):
        mm.read_key_file(str(tmp_path / "bad.txt"))


def run_example(command, folder, server_key=None, key=None, env=None, timeout=120):
    """The real server (mvmocap serve; with `server_key`, sensor 1's key) and the example program
    sending 30 frames to it (signed with `key`): the recording's fused positions."""
    args = ["--method", "average", "--record", folder / "out.rec"]
    if server_key is not None:
        mm.write_key_file(str(folder / "keys.txt"), {1: server_key})
        args += ["--keys", folder / "keys.txt"]
    with running_server(*args) as server:
        sender = [*command, "127.0.0.1", server.port, "1", "30"] + ([key.hex()] if key is not None else [])
        done = subprocess.run(sender, capture_output=True, text=True, timeout=timeout, env=env)
        assert done.returncode == 0, done.stderr
        assert "sent 30 frames of sensor 1" in done.stdout
    rec = mm.read_recording(folder / "out.rec")
    return rec.stack()[2] if rec.frames else np.zeros((0, 1, 25, 3))


def check_fused(positions):
    """The example's body: Kinect v2's standing pose 2.5 m away, 1 cm further to the side each frame.
    The server fuses at a regular grid of instants at the sender's measured rate; the example's
    frames come at its sleep's pace, so a fused frame is its body interpolated between two frames."""
    assert len(positions) >= 26  # 30 sent on loopback, ~33 ms apart
    frame = positions[:, 0, 0, 0] / 0.01  # SpineBase's x: the frame number (fractional between two), in cm
    # (the last instant may lie up to an eighth of an interval past the last frame: predicted)
    assert np.all(np.diff(frame) > 0) and frame[0] >= -1e-3 and 27 <= frame[-1] <= 29 + 0.2
    np.testing.assert_allclose(positions[:, 0, 0, 1:], [[0.0, 2.5]] * len(positions), atol=1e-6)


@pytest.mark.slow
@needs_cc
def test_the_example_streams_to_the_real_server(tmp_path, lib):
    exe = build(CC, tmp_path / "send_body", EXAMPLE, *SOURCES, "-lm")
    check_fused(run_example([str(exe)], tmp_path))
    # Signed with sensor 1's key: fused by a server that has it; unsigned, dropped by it.
    key = bytes(range(100, 132))
    for name, client_key, fused in (("signed", key, True), ("unsigned", None, False)):
        (tmp_path / name).mkdir()
        positions = run_example([str(exe)], tmp_path / name, server_key=key, key=client_key)
        if fused:
            check_fused(positions)
        else:
            assert len(positions) == 0
    # Bad arguments: a message and exit 2; a host that does not resolve: its reason and exit 1.
    done = subprocess.run([str(exe)], capture_output=True, text=True, timeout=30)
    assert done.returncode == 2 and "usage: send_body HOST PORT SENSOR_ID FRAMES" in done.stderr
    done = subprocess.run([str(exe), "no-such-host.invalid", "9750", "1", "1"], capture_output=True, text=True, timeout=30)
    assert done.returncode == 1 and "does not resolve" in done.stderr


@needs(MINGW is not None, "needs Debian's mingw-w64 (x86_64-w64-mingw32-gcc) to build for Windows")
def test_it_cross_compiles_for_windows(tmp_path):
    dll = build(MINGW, tmp_path / "mvmocap_sender.dll", "-shared", "-DMVMOCAP_SENDER_BUILDING",
                *SOURCES, f"-Wl,--out-implib,{tmp_path / 'libmvmocap_sender.dll.a'}", "-lws2_32")
    assert dll.read_bytes()[:2] == b"MZ"
    exe = build(MINGW, tmp_path / "send_body.exe", EXAMPLE, "-DMVMOCAP_SENDER_SHARED", f"-L{tmp_path}",
                "-lmvmocap_sender", "-lws2_32")
    assert exe.read_bytes()[:2] == b"MZ"


@pytest.mark.slow
@needs(MINGW is not None and WINE is not None, "needs Debian's mingw-w64 and wine to run the Windows build here")
def test_the_windows_build_streams_to_the_real_server_under_wine(tmp_path):
    exe = build(MINGW, tmp_path / "send_body.exe", EXAMPLE, *SOURCES, "-static", "-lws2_32")
    env = dict(os.environ, WINEPREFIX=str(tmp_path / "wineprefix"), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
    check_fused(run_example([WINE, str(exe)], tmp_path, env=env, timeout=300))
