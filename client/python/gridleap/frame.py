"""The binary frame of the stream (proto/frame.md)."""
import struct
from dataclasses import dataclass

MAGIC = 0x52464C47
PROTOCOL_VERSION = 1
HEADER_SIZE = 48
FLAG_CONVERGED = 1
FLAG_MOVING = 2
_FMT = "<IHHIIHHIIBBHQII"
_CODECS = {1: "jpeg", 2: "png"}


class FrameError(ValueError):
    """A frame message that breaks proto/frame.md; ``field`` names what is wrong."""

    def __init__(self, field, message):
        super().__init__(message)
        self.field = field


@dataclass
class FrameHeader:
    version: int
    header_size: int
    seq: int
    input: int
    pass_: int
    flags: int
    width: int
    height: int
    codec: str
    quality: int
    server_time_us: int
    payload_length: int
    render_us: int

    @property
    def converged(self):
        return bool(self.flags & FLAG_CONVERGED)

    @property
    def moving(self):
        return bool(self.flags & FLAG_MOVING)


def decode_frame(data):
    """Returns (FrameHeader, payload bytes); raises FrameError."""
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise FrameError("header", f"frame: {len(data)} bytes, shorter than the 48-byte header")
    (magic, version, header_size, seq, inp, pss, flags, w, h, codec, quality, _reserved,
     t_us, length, render_us) = struct.unpack_from(_FMT, data)
    if magic != MAGIC:
        raise FrameError("magic", "frame: bad magic")
    if version != PROTOCOL_VERSION:
        raise FrameError("version", f"frame: unknown protocol version {version}")
    if header_size < HEADER_SIZE:
        raise FrameError("header_size", f"frame: header_size {header_size} below 48")
    if codec not in _CODECS:
        raise FrameError("codec", f"frame: unknown codec {codec}")
    if len(data) < header_size or len(data) - header_size != length:
        raise FrameError("payload_length",
                         f"frame: payload_length {length} does not match the {len(data)}-byte message")
    head = FrameHeader(version, header_size, seq, inp, pss, flags, w, h, _CODECS[codec], quality,
                       t_us, length, render_us)
    return head, data[header_size:]
