"""A ground station's UDP socket for tests that drive a `MavlinkEndpoint` in their own process:
pymavlink messages or raw frames to the airship's link, and every message that came back."""

from __future__ import annotations

import socket

from autopilot.mavlink.messages import mavlink


class GroundSocket:
    """Bound on loopback (``port`` 0: any free one); ``airship`` is the endpoint's address, set by
    the test once the endpoint is up. ``read_timeout_s`` is how long `received` waits for more."""

    def __init__(self, port: int = 0, src_system: int = 245, read_timeout_s: float = 0.05) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.read_timeout_s = read_timeout_s
        self.mav = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=190)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.airship: tuple[str, int] | None = None

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.airship)

    def send_raw(self, frame: bytes) -> None:
        self.sock.sendto(frame, self.airship)

    def received(self) -> list:
        """Everything that has arrived (the endpoint answers before it returns from poll)."""
        out = []
        self.sock.settimeout(self.read_timeout_s)
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except (TimeoutError, BlockingIOError):
                return out
            out += [m for m in self.parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]

    def close(self) -> None:
        self.sock.close()
