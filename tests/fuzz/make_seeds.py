#!/usr/bin/env python3
"""Writes the seed corpora of the fuzz harnesses: tests/fuzz/<harness>/ (a handful of small,
valid inputs each, in the formats the readers and the protocol take). Standard library only;
the .glstore seeds are made by `gridleap import` (pass --gridleap, else they are kept as they are).

    python3 tests/fuzz/make_seeds.py [--gridleap build/release/server/cli/gridleap]
"""
import argparse
import gzip
import json
import pathlib
import struct
import subprocess
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def put(harness, name, data):
    d = HERE / harness
    d.mkdir(exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def ramp(n, mod=251):
    return bytes((i * 7) % mod for i in range(n))


def raw_seeds():
    # prefix: dtype | big-endian << 2, then dims - 1 and the x spacing (fuzz_raw.cpp)
    put("raw", "u8_4x4x4", bytes([0, 3, 3, 3, 0]) + ramp(64))
    put("raw", "u16be_2x3x4", bytes([1 | 4, 1, 2, 3, 1]) + ramp(48))
    put("raw", "i16_3x2x2", bytes([2, 2, 1, 1, 0]) + ramp(24))
    put("raw", "f32_2x2x2", bytes([3, 1, 1, 1, 2]) + struct.pack("<8f", *[0.5 * i for i in range(8)]))
    put("raw", "short_u8", bytes([0, 7, 7, 7, 0]) + ramp(10))


def nrrd(dtype, sizes, encoding, payload, extra=""):
    head = (f"NRRD0004\ntype: {dtype}\ndimension: {len(sizes)}\nsizes: {' '.join(map(str, sizes))}\n"
            f"encoding: {encoding}\nendian: little\n{extra}\n")
    return head.encode() + payload


def nrrd_seeds():
    put("nrrd", "u8_raw.nrrd", nrrd("uint8", [4, 3, 2], "raw", ramp(24)))
    put("nrrd", "u16_gzip.nrrd", nrrd("uint16", [2, 2, 2], "gzip", gzip.compress(ramp(16), mtime=0)))
    put("nrrd", "f32_ascii.nrrd", nrrd("float", [2, 2, 1], "ascii", b"0.5 1.5 2.5 -1\n"))
    put("nrrd", "i16_spacing.nrrd",
        nrrd("short", [2, 2, 2], "raw", ramp(16), "space directions: (1,0,0) (0,2,0) (0,0,3)\nspace: RAS\n"))
    put("nrrd", "f64_raw.nrrd", nrrd("double", [2, 1, 2], "raw", struct.pack("<4d", 0, 1, 2, 3)))


def nifti(dims, datatype, bitpix, payload, slope=0.0):
    hdr = bytearray(348)
    struct.pack_into("<i", hdr, 0, 348)
    struct.pack_into("<8h", hdr, 40, 3, *dims, 1, 1, 1, 1)
    struct.pack_into("<hh", hdr, 70, datatype, bitpix)
    struct.pack_into("<8f", hdr, 76, 1, 1.0, 1.5, 2.0, 1, 1, 1, 1)
    struct.pack_into("<f", hdr, 108, 352.0)  # vox_offset
    struct.pack_into("<ff", hdr, 112, slope, 0.0)  # scl_slope, scl_inter
    hdr[344:348] = b"n+1\0"
    return bytes(hdr) + b"\0\0\0\0" + payload


def nifti_seeds():
    # first byte: 0 .nii, 1 .nii.gz (fuzz_nifti.cpp)
    u8 = nifti((3, 2, 2), 2, 8, ramp(12))
    put("nifti", "u8.nii", b"\0" + u8)
    put("nifti", "u8.nii.gz", b"\1" + gzip.compress(u8, mtime=0))
    put("nifti", "i16.nii", b"\0" + nifti((2, 2, 2), 4, 16, ramp(16)))
    put("nifti", "f32_scaled.nii", b"\0" + nifti((2, 1, 2), 16, 32, struct.pack("<4f", 0, 1, 2, 3), 2.0))
    put("nifti", "i32.nii", b"\0" + nifti((2, 2, 1), 8, 32, struct.pack("<4i", -5, 0, 5, 70000)))


def tiff(pages, width, height, bits, fmt=1):
    """A little-endian multi-page baseline TIFF, one strip per page, uncompressed."""
    out = bytearray(b"II*\0\0\0\0\0")
    prev_link = 4
    for page in pages:
        strip_off = len(out)
        out += page
        if len(out) % 2:
            out += b"\0"
        tags = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, bits), (259, 3, 1, 1),
                (262, 3, 1, 1), (273, 4, 1, strip_off), (277, 3, 1, 1), (278, 4, 1, height),
                (279, 4, 1, len(page)), (339, 3, 1, fmt)]
        ifd = len(out)
        struct.pack_into("<I", out, prev_link, ifd)
        out += struct.pack("<H", len(tags))
        for tag, typ, count, value in tags:
            out += struct.pack("<HHI", tag, typ, count)
            out += struct.pack("<HH", value, 0) if typ == 3 else struct.pack("<I", value)
        prev_link = len(out)
        out += b"\0\0\0\0"
    return bytes(out)


def tiff_seeds():
    # first byte: bit 0 a folder of single-page files, bit 1 a third, truncated page (fuzz_tiff.cpp)
    put("tiff", "u8_3pages.tif", b"\0" + tiff([ramp(12), ramp(12)[::-1], ramp(12)], 4, 3, 8))
    put("tiff", "u16_2pages.tif", b"\0" + tiff([ramp(16), ramp(16)], 4, 2, 16))
    put("tiff", "f32_1page.tif", b"\0" + tiff([struct.pack("<4f", 0, 1, 2, 3)], 2, 2, 32, 3))
    put("tiff", "i16_folder.tif", b"\1" + tiff([ramp(8)], 2, 2, 16, 2))
    put("tiff", "u8_folder_cut.tif", b"\3" + tiff([ramp(30)], 6, 5, 8))


def glstore_seeds(gridleap):
    if not gridleap:
        return
    with tempfile.TemporaryDirectory() as tmp:
        src = pathlib.Path(tmp) / "v.raw"
        src.write_bytes(bytes(((x * 3 + y * 5 + z * 7) // 4) % 256
                              for z in range(17) for y in range(18) for x in range(20)))
        for codec in ("lz4", "zstd", "none"):
            out = pathlib.Path(tmp) / f"{codec}.glstore"
            subprocess.run([gridleap, "import", str(src), "-o", str(out), "--dims", "20,18,17",
                            "--dtype", "uint8", "--brick", "16", "--compress", codec, "-q"],
                           check=True, stdout=subprocess.DEVNULL)
            data = out.read_bytes()
            # first byte: bit 0 recompute the checksums (fuzz_glstore.cpp)
            put("glstore", f"u8_{codec}", b"\1" + data)
        put("glstore", "u8_lz4_as_is", b"\0" + (pathlib.Path(tmp) / "lz4.glstore").read_bytes())


def json_seeds():
    tf = {"range": [0, 1], "colors": [[0, 0, 0, 0], [1, 1, 1, 1]], "opacity": [[0, 0], [0.5, 0.1], [1, 0.8]]}
    cam = {"eye": [0, 0, 2.5], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y": 30}
    ortho = {"eye": [2, 1, 0], "target": [0, 0, 0], "up": [0, 0, 1], "projection": "orthographic", "height": 1.2}
    msgs = {
        "hello": {"type": "hello", "protocol": 1, "token": "t"},
        "open": {"type": "open", "dataset": "mandelbulb", "id": 3},
        "camera": {"type": "camera", "camera": cam, "id": 4, "moving": True},
        "tf": {"type": "tf", "tf": tf, "moving": False},
        "viewport": {"type": "viewport", "width": 640, "height": 480, "dpr": 2},
        "options": {"type": "options", "shading": True, "quality": {"moving": 50, "still": 90},
                    "still_format": "png", "preview": 4},
        "ack": {"type": "ack", "seq": 17},
    }
    for name, m in msgs.items():
        put("stream_message", name + ".json", json.dumps(m))
    put("render_request", "minimal.json", json.dumps({"dataset": "mandelbulb"}))
    put("render_request", "full.json", json.dumps(
        {"dataset": "mandelbulb", "camera": cam, "tf": tf, "width": 64, "height": 48, "format": "jpeg",
         "quality": 80, "step": 0.5, "ert": 0.99, "pixel_error": 1.5, "full_res": False, "shading": True,
         "max_passes": 20, "background": [0.1, 0.2, 0.3]}))
    put("render_request", "ortho.json", json.dumps({"dataset": "x", "camera": ortho, "format": "exr"}))
    job = {"dataset": "procedural:marschner-lobb?size=64", "width": 96, "height": 72, "format": "exr"}
    put("batch_job", "orbit.json", json.dumps(dict(job, camera_path={"orbit": {
        "frames": 6, "axis": [0, 0, 1], "elevation": 20, "distance": 2.2}})))
    put("batch_job", "zoom.json", json.dumps(dict(job, camera_path={"zoom": {"frames": 4, "from": 3, "to": 1.5}})))
    put("batch_job", "keyframes_tf.json", json.dumps(dict(job, camera_path={"keyframes": [
        {"frame": 0, "eye": [0, 0, 2], "target": [0, 0, 0]}, {"frame": 3, "eye": [0, 2, 0], "target": [0, 0, 0]}]},
        tf_keyframes=[{"frame": 0, "tf": tf}, {"frame": 3, "tf": dict(tf, range=[0, 3])}])))
    # first byte: bit 0 camera, else TF (fuzz_core_json.cpp)
    put("core_json", "tf.json", "\0" + json.dumps(tf))
    put("core_json", "tf_norange.json", "\0" + json.dumps({"colors": tf["colors"], "opacity": tf["opacity"]}))
    put("core_json", "camera.json", "\1" + json.dumps(cam))
    put("core_json", "ortho.json", "\1" + json.dumps(ortho))


def frame_seeds():
    # the protocol's own test vectors (proto/vectors), good and bad
    for f in sorted((ROOT / "proto" / "vectors").glob("*.bin")):
        if f.stat().st_size <= 4096:
            put("frame", f.name, f.read_bytes())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gridleap", help="gridleap binary (for the .glstore seeds)")
    a = ap.parse_args()
    raw_seeds()
    nrrd_seeds()
    nifti_seeds()
    tiff_seeds()
    glstore_seeds(a.gridleap)
    json_seeds()
    frame_seeds()


if __name__ == "__main__":
    main()
