#!/usr/bin/env python3
"""Writes the frame test vectors (see ../frame.md) with nothing but struct, so that the decoders
under test (C++, JavaScript, Python) are checked against an independent writer."""
import json
import pathlib
import struct

HERE = pathlib.Path(__file__).resolve().parent
FMT = "<IHHIIHHIIBBHQII"  # 48 bytes
MAGIC = 0x52464C47

# A 1x1 PNG of one red pixel and a fake JPEG body: decoders of the header must not look inside.
PNG_1x1 = bytes.fromhex(
    "89504e470d0a1a0a0000000d4948445200000001000000010802000000907753de"
    "0000000c4944415408d763f8cfc000000301010018dd8db00000000049454e44ae426082")


def frame(seq, inp, pss, flags, w, h, codec, quality, t_us, payload, render_us,
          magic=MAGIC, version=1, header_size=48, length=None, reserved=0):
    n = len(payload) if length is None else length
    head = struct.pack(FMT, magic, version, header_size, seq, inp, pss, flags, w, h, codec,
                       quality, reserved, t_us, n, render_us)
    return head + b"\0" * (header_size - 48 if header_size > 48 else 0) + payload


def fields(seq, inp, pss, flags, w, h, codec, quality, t_us, payload, render_us, header_size=48):
    return {"version": 1, "header_size": header_size, "seq": seq, "input": inp, "pass": pss,
            "flags": flags, "converged": bool(flags & 1), "moving": bool(flags & 2),
            "width": w, "height": h, "codec": {1: "jpeg", 2: "png"}[codec], "quality": quality,
            "server_time_us": t_us, "payload_length": len(payload), "render_us": render_us}


def main():
    good = {
        "png_converged": (7, 3, 12, 1, 1, 1, 2, 0, 1765584000123456, PNG_1x1, 48211),
        "jpeg_moving": (1, 4294967295, 1, 2, 320, 200, 1, 55, 1, b"\xff\xd8\xff\xe0fakejpeg\xff\xd9", 900),
        "big_numbers": (4294967295, 65536, 65535, 0, 8192, 8192, 1, 100, (1 << 53) - 1,
                        bytes(range(256)), 4294967295),
        "empty_payload": (2, 0, 2, 0, 16, 16, 2, 0, 0, b"", 0),
    }
    for name, args in good.items():
        (HERE / f"{name}.bin").write_bytes(frame(*args))
        (HERE / f"{name}.json").write_text(json.dumps(
            {"header": fields(*args), "payload_hex": args[9].hex()}, indent=1) + "\n")
    # A header that is longer than 48 bytes (a later minor version): readers skip it.
    args = (5, 1, 3, 1, 2, 2, 2, 0, 99, b"abc", 7)
    (HERE / "longer_header.bin").write_bytes(frame(*args, header_size=56))
    (HERE / "longer_header.json").write_text(json.dumps(
        {"header": fields(*args, header_size=56), "payload_hex": b"abc".hex()}, indent=1) + "\n")
    base = (1, 1, 1, 1, 1, 1, 2, 0, 0, PNG_1x1, 0)
    bad = {
        "bad_magic": (frame(*base, magic=0x52464C48), "magic"),
        "bad_version": (frame(*base, version=2), "version"),
        "bad_header_size": (frame(*base, header_size=40)[:48], "header_size"),
        "truncated_header": (frame(*base)[:47], "header"),
        "short_payload": (frame(*base, length=len(PNG_1x1) + 1), "payload_length"),
        "long_payload": (frame(*base, length=len(PNG_1x1) - 1), "payload_length"),
        "bad_codec": (frame(1, 1, 1, 1, 1, 1, 9, 0, 0, PNG_1x1, 0), "codec"),
    }
    for name, (data, field) in bad.items():
        (HERE / f"{name}.bin").write_bytes(data)
        (HERE / f"{name}.json").write_text(json.dumps({"error": field}) + "\n")


if __name__ == "__main__":
    main()
