"""The live system from Python: `sensor` (a sensor's stream to the server), `server` (the fusion
server in this process or the native one as a child, its fused frames delivered here), `streams`
(the fused frames relayed over LSL and OSC), `replay` (recorded skeletons streamed as live sensors)
and `programs` (the package's native programs, found)."""

from .programs import native_binary, server_binary
from .sensor import SensorClient, parse_endpoint
from .server import Server

__all__ = ["SensorClient", "Server", "parse_endpoint", "native_binary", "server_binary"]
