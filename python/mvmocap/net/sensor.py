"""A sensor's stream to the server from Python: one UDP datagram per frame."""

from __future__ import annotations

import socket
import time

from .._core import FUSED_SENSOR_ID, encode_frame

__all__ = ["parse_endpoint", "SensorClient"]


def parse_endpoint(text: str, what: str = "address") -> tuple[str, int]:
    """'HOST:PORT' (or 'udp://HOST:PORT', '[v6]:PORT') -> (host, port); ValueError naming `what`."""
    spec = text[len("udp://"):] if text.startswith("udp://") else text
    host, sep, port = spec.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{what}: expected HOST:PORT, got {text!r}")
    return host.strip("[]") or "127.0.0.1", int(port)


class SensorClient:
    """One sensor PC's stream: ``send`` encodes a frame and sends it as one UDP datagram.

    ``timestamp_us`` (the capture instant) defaults to this machine's clock (microseconds), and the
    datagram's age at send (protocol version 2: microseconds from capture to sending) is then 0.
    With a ``timestamp_us`` of its own, give ``age_us`` too (only the caller knows which clock its
    timestamps are on): without it the age is unknown, and the datagram is protocol version 1 (the
    server then cannot tell the tracker's latency from the clock offset, and says so).
    ``sequence`` counts up from 0.
    With ``key`` (this sensor's shared key, bytes, as in the server's ``--keys`` file) every
    datagram is signed (HMAC-SHA256, docs/protocol.md).
    """

    def __init__(self, host: str, port: int, sensor_id: int, key: bytes | None = None):
        if not 0 <= int(sensor_id) < FUSED_SENSOR_ID:
            raise ValueError(f"sensor_id: must be 0..{FUSED_SENSOR_ID - 1}, got {sensor_id}")
        self.sensor_id = int(sensor_id)
        self.sequence = 0
        self.key = key
        if key is not None:  # checks the key now rather than at the first frame
            encode_frame(0, 0, 0, [[[0.0, 0.0, 0.0]]], [[0]], key=key)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._address = (host, int(port))
        self._sock = socket.socket(family, socket.SOCK_DGRAM)

    def send(self, positions, states, timestamp_us: int | None = None, body_ids=None, confidence=None,
             age_us: int | None = None) -> bytes:
        """positions (B, N, 3) metres in the sensor's camera space, states (B, N). Returns the datagram."""
        if timestamp_us is None:
            timestamp_us, age_us = time.time_ns() // 1000, 0
        aged = {"version": 1} if age_us is None else {"age_us": int(age_us)}
        data = encode_frame(self.sensor_id, self.sequence & 0xFFFFFFFF, int(timestamp_us), positions, states,
                            body_ids, confidence, key=self.key, **aged)
        self._sock.sendto(data, self._address)
        self.sequence += 1
        return data

    def send_raw(self, data: bytes) -> None:
        """Sends bytes as they are (tests, relays)."""
        self._sock.sendto(data, self._address)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
