"""The fusion server from Python: the engine in this process, or the native ``mvmocap-server`` as
a child, its fused frames delivered here."""

from __future__ import annotations

import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Iterator, Sequence

from .. import _core
from .._core import Frame, decode_frame
from .programs import server_binary
from .sensor import parse_endpoint

__all__ = ["Server"]


def _option_table() -> dict:
    """The server's options by their Python names (sync_window for --sync-window)."""
    return {o.name.replace("-", "_"): o for o in _core.server_options()}


def _option_values(options: dict) -> list[tuple[str, str]]:
    """mm.Server's keyword arguments as (option name, text) pairs in the table's order (a switch's
    text is "true")."""
    table = _option_table()
    for name in options:
        if name not in table:
            raise TypeError(f"Server: unknown option {name!r} (known: {', '.join(table)}; mvmocap-server --help)")
    pairs = []
    for name, opt in table.items():
        value = options.get(name)
        if value is None or value is False:
            continue
        if not opt.metavar:  # a switch
            if value is not True:
                raise TypeError(f"Server: {name} is a switch: True or False, not {value!r}")
            pairs.append((opt.name, "true"))
            continue
        values = list(value) if opt.repeatable and isinstance(value, (list, tuple)) else [value]
        pairs += [(opt.name, os.fspath(v) if isinstance(v, os.PathLike) else str(v)) for v in values]
    return pairs


class Server:
    """The fusion server, its fused frames delivered to this process.

    >>> with Server(method="physical", profile="me.json", rig="rig.json") as server:   # doctest: +SKIP
    ...     client = SensorClient(*server.address, sensor_id=0)
    ...     for frame in server.frames(timeout=1.0): ...

    Keyword arguments are the server's options (``mvmocap-server --help``, ``mm.server_options()``)
    with underscores: ``method="physical"``, ``rig="rig.json"``, ``sync_window=10``,
    ``output=["udp://HOST:PORT", ...]``, ``spin=True``; ``config`` is a ``--config`` JSON file whose
    settings these override (a list given here replaces the file's, as on the command line).
    ``listen`` defaults to a free port on 127.0.0.1 (``address`` says
    which). Besides sending to its outputs the server sends every fused frame to a socket of this
    object: ``frames()`` iterates them.

    By default the server runs in this process: the C++ core's UDP server on a thread of its own,
    without the GIL; ``stats`` reads its statistics live (a ``ServerStats``) and ``log`` holds its
    log lines. ``binary=True`` runs the native ``mvmocap-server`` as a child process instead (as
    deployed; ``extra``: more of its flags as a list), whose statistics arrive every
    ``stats_interval`` seconds and at exit.
    """

    def __init__(self, listen: str = "127.0.0.1:0", *, config=None, binary: bool = False,
                 extra: Sequence[str] = (), start: bool = True, echo: bool = False, **options):
        if extra and not binary:
            raise TypeError("Server: extra flags are for binary=True; give options as keyword arguments")
        self._inbox = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._inbox.bind(("127.0.0.1", 0))
        self._inbox.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        inbox = f"udp://127.0.0.1:{self._inbox.getsockname()[1]}"
        self.config = None if config is None else os.fspath(config)
        outputs = options.pop("output", None)
        if outputs is None and self.config:  # the file's outputs, and this object's (which would replace them)
            from_file = _core.ServerSettings()
            from_file.apply_arguments([("config", self.config)])
            outputs = from_file.output
        outputs = [outputs] if isinstance(outputs, (str, os.PathLike)) else list(outputs or [])
        self._pairs = _option_values({"listen": listen, **options, "output": [*outputs, inbox]})
        self.binary = binary
        self.args: list[str] = []
        if binary:
            switches = {o.name for o in _core.server_options() if not o.metavar}
            self.args = [server_binary()] + (["--config", self.config] if self.config else [])
            for name, value in self._pairs:
                self.args += [f"--{name}"] if name in switches else [f"--{name}", value]
            self.args += ["--stats-format", "json", *extra]
        self.process: subprocess.Popen | None = None
        self.address: tuple[str, int] | None = None
        self.log: list[str] = []
        self.echo = echo  # also print the server's log lines on this process's stderr
        self._stats = None
        self._server = None
        self._thread: threading.Thread | None = None
        self._lines: queue.Queue = queue.Queue()
        if start:
            self.start()

    @property
    def stats(self):
        """The server's statistics (a ServerStats): live in process; from a child process, the
        latest it printed (None before the first)."""
        if self._server is not None and self._thread is not None and self._thread.is_alive():
            return self._server.stats()
        return self._stats

    def _line(self, line: str) -> None:
        self.log.append(line)
        if self.echo:
            print(line, file=sys.stderr, flush=True)

    def start(self, timeout: float = 10.0) -> "Server":
        if not self.binary:
            settings = _core.ServerSettings()
            settings.apply_arguments(([("config", self.config)] if self.config else []) + self._pairs)
            self._server = _core._Server(settings)
            self._server.on_log(lambda text: [self._line(t) for t in text.rstrip("\n").split("\n")])
            host, port = parse_endpoint(self._server.address, "server address")
            self.address = (host, port)
            self._thread = threading.Thread(target=self._server.run, name="mvmocap-server", daemon=True)
            self._thread.start()
            return self
        self.process = subprocess.Popen(self.args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, text=True)

        def pump():
            for line in self.process.stderr:
                line = line.rstrip("\n")
                if line.startswith(("stats ", "final ")):
                    self._stats = _core.ServerStats.from_json(line.split(" ", 1)[1])
                else:
                    self.log.append(line)
                if self.echo:
                    print(line, file=sys.stderr, flush=True)
                self._lines.put(line)

        self._pump = threading.Thread(target=pump, daemon=True)
        self._pump.start()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self._lines.get(timeout=0.05)
            except queue.Empty:
                if self.process.poll() is not None:
                    break
                continue
            if "listening on " in line:
                host, port = parse_endpoint(line.split("listening on ", 1)[1].split(" ")[0], "server address")
                self.address = (host, port)
                return self
        self.stop()
        raise RuntimeError("mvmocap-server did not start: " + " | ".join(self.log[-5:]))

    @property
    def running(self) -> bool:
        if self._thread is not None:
            return self._thread.is_alive()
        return self.process is not None and self.process.poll() is None

    def frames(self, timeout: float = 1.0, count: int | None = None) -> Iterator[Frame]:
        """Fused frames as they arrive; ends after `timeout` seconds without one or after `count`."""
        self._inbox.settimeout(timeout)
        got = 0
        while count is None or got < count:
            try:
                data = self._inbox.recv(65536)
            except socket.timeout:
                return
            got += 1
            yield decode_frame(data)

    def stop(self, timeout: float = 10.0) -> int:
        """Stops the server: it fuses what is pending and closes its recording. Returns the exit
        status (0 in process)."""
        if self._thread is not None:
            if self._thread.is_alive():
                self._server.stop()
                self._thread.join(timeout)
                self._stats = self._server.stats()
            return 0
        if self.process is None:
            return 0
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._pump.join(2.0)  # it has read the final statistics once stderr closes
        return self.process.returncode

    def close(self) -> None:
        self.stop()
        self._server = None  # an in-process server's sockets close with it
        self._inbox.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
