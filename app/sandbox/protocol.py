"""Frames on the sandbox pipes: a 4-byte big-endian length, then that many bytes of UTF-8 JSON.

The same framing joins host <-> warm parent and warm parent <-> child. Readers bound the frame
size, so a hostile child cannot make its parent allocate without limit.
"""

from __future__ import annotations

import json
import os
import select
import struct
import time

TYPE_CHECKING = False  # typing stays out of the warm parent (see app.sandbox.profiles)
if TYPE_CHECKING:
    from typing import Any

MAX_FRAME_BYTES = 8 * 1024 * 1024
_HEADER = struct.Struct(">I")


class ProtocolError(Exception):
    """The peer sent something that is not a frame, or closed the pipe."""


class FrameTimeout(Exception):
    """No complete frame arrived before the deadline."""


def encode(message: dict[str, Any]) -> bytes:
    body = json.dumps(message, separators=(",", ":"), default=repr).encode()
    return _HEADER.pack(len(body)) + body


def send(fd: int, message: dict[str, Any]) -> None:
    send_frame(fd, encode(message))


def send_frame(fd: int, frame: bytes) -> None:
    """Write one already encoded frame (header included), e.g. one passed on unchanged."""
    data = memoryview(frame)
    while data:
        n = os.write(fd, data)
        data = data[n:]


class Reader:
    """Reads frames from one fd, keeping what it read past a frame for the next call."""

    def __init__(self, fd: int, max_frame_bytes: int = MAX_FRAME_BYTES) -> None:
        self.fd = fd
        self.max_frame_bytes = max_frame_bytes
        self._buf = bytearray()

    def _fill(self, deadline: float | None, want: int) -> None:
        if deadline is not None:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise FrameTimeout()
            ready, _, _ = select.select([self.fd], [], [], remaining)
            if not ready:
                raise FrameTimeout()
        # ask for about what the frame still needs: a 64 KiB read buffer for a 200-byte frame
        # costs a freshly forked child page copies for nothing
        chunk = os.read(self.fd, min(max(want, 4096), 1 << 20))
        if not chunk:
            raise ProtocolError("pipe closed")
        self._buf += chunk

    def recv(self, deadline: float | None = None) -> dict[str, Any]:
        """The next frame; ``deadline`` is a ``time.monotonic()`` value, None waits forever."""
        return self.recv_frame(deadline)[0]

    def recv_frame(self, deadline: float | None = None) -> tuple[dict[str, Any], bytes]:
        """The next frame, decoded and as received (header included), to pass on unchanged."""
        while len(self._buf) < 4:
            self._fill(deadline, 4 - len(self._buf))
        (size,) = _HEADER.unpack_from(self._buf)
        if size > self.max_frame_bytes:
            raise ProtocolError(f"frame of {size} bytes exceeds {self.max_frame_bytes}")
        while len(self._buf) < 4 + size:
            self._fill(deadline, 4 + size - len(self._buf))
        frame = bytes(self._buf[: 4 + size])
        del self._buf[: 4 + size]
        try:
            message = json.loads(frame[4:])
        except ValueError as exc:
            raise ProtocolError(f"frame is not JSON: {exc}") from None
        except RecursionError:
            raise ProtocolError("frame nests too deeply") from None
        if not isinstance(message, dict):
            raise ProtocolError("frame is not a JSON object")
        return message, frame
