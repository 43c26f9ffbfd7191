"""Writes the OME-Zarr test images with zarr-python and ome-zarr-py, and beside each the arrays
it wrote (raw, x fastest, host byte order), so the C++ tests compare gridleap's reading with
what these libraries wrote. Usage: zarr_fixtures.py OUT_DIR; writes OUT_DIR/manifest.json,
whose paths are relative to OUT_DIR (the folder may be renamed)."""
import json
import os
import sys

import numpy as np
import numcodecs
import zarr
from zarr.codecs import BloscCodec, BytesCodec, Crc32cCodec, GzipCodec, TransposeCodec, ZstdCodec

out = sys.argv[1]
os.makedirs(out, exist_ok=True)
rng = np.random.default_rng(12)
cases, bad = [], []


def field(shape, dtype):
    """A smooth field plus noise, so that chunks differ and compress."""
    z, y, x = np.meshgrid(*[np.linspace(0, 1, n) for n in shape], indexing="ij")
    f = np.sin(7 * x) * np.cos(5 * y) + z + 0.2 * rng.standard_normal(shape)
    if np.dtype(dtype).kind == "f":
        return f.astype(dtype)
    info = np.iinfo(dtype)
    lo, hi = max(info.min, -3000), min(info.max, 3000)
    return np.clip(lo + (f - f.min()) / (f.max() - f.min()) * (hi - lo), lo, hi).astype(dtype)


def halve(a, axes):
    """The mean of 2 children along each axis in `axes` (the level an own pyramid brings)."""
    for ax in axes:
        n = a.shape[ax] // 2 * 2
        s = [slice(None)] * a.ndim
        s[ax] = slice(0, n)
        a = a[tuple(s)]
        a = a.reshape(a.shape[:ax] + (n // 2, 2) + a.shape[ax + 1:]).mean(axis=ax + 1)
    return a


def axes_meta(names):
    kind = {"t": "time", "c": "channel"}
    return [{"name": n, "type": kind.get(n, "space")} for n in names]


def multiscales(names, paths, scales, version):
    return [{"version": version, "name": "img", "axes": axes_meta(names),
             "datasets": [{"path": p, "coordinateTransformations": [{"type": "scale", "scale": s}]}
                          for p, s in zip(paths, scales)]}]


def write(name, fmt, levels, names="zyx", sel=None, spacing=(1.0, 1.0, 1.0), omero=None, **kw):
    """levels: full N-d arrays per level. sel: (c, t). kw: create_array arguments per format."""
    path = os.path.join(out, name + ".ome.zarr")
    g = zarr.open_group(path, mode="w", zarr_format=fmt)
    paths, scales, raws = [], [], []
    for L, a in enumerate(levels):
        arr = g.create_array(str(L), shape=a.shape, dtype=a.dtype, **kw)
        arr[...] = a
        paths.append(str(L))
        sc = []
        for i, n in enumerate(names):
            if n in "zyx":
                s0 = spacing["zyx".index(n)]
                sc.append(s0 * levels[0].shape[i] / a.shape[i])
            else:
                sc.append(1.0)
        scales.append(sc)
        # The selected channel and time step as z, y, x.
        v = a[tuple(sel[1] if n == "t" else sel[0] if n == "c" else slice(None) for n in names)]
        while v.ndim < 3:
            v = v[np.newaxis]
        raw = f"{name}.L{L}.raw"
        np.ascontiguousarray(v).astype(v.dtype.newbyteorder("=")).tofile(os.path.join(out, raw))
        raws.append({"raw": raw, "dims": [v.shape[2], v.shape[1], v.shape[0]]})
    ms = multiscales(names, paths, scales, "0.4" if fmt == 2 else "0.5")
    attrs = {"multiscales": ms}
    if omero:
        attrs["omero"] = omero
    if fmt == 2:
        g.attrs.update(attrs)
    else:
        g.attrs.update({"ome": dict(version="0.5", **attrs)})
    spec = os.path.relpath(path, out) + (f"?c={sel[0]}&t={sel[1]}" if sel else "")
    cases.append({"name": name, "spec": spec, "dtype": str(np.dtype(levels[0].dtype).newbyteorder("=").name),
                  "spacing": list(spacing)[::-1], "levels": raws})
    return path


def pyramid(a, n, axes=(0, 1, 2)):
    out = [a]
    for _ in range(n - 1):
        h = halve(out[-1].astype(np.float64), axes)
        out.append(h.astype(a.dtype) if a.dtype.kind == "f" else np.floor(h + 0.5).astype(a.dtype))
    return out


v2 = lambda comp, sep=".", **k: dict(chunks=k.pop("chunks", (32, 32, 32)), compressors=comp,
                                     chunk_key_encoding={"name": "v2", "separator": sep}, **k)

# Zarr v2 (NGFF 0.4): each compressor, both separators, both byte orders.
a16 = field((64, 64, 64), "<u2")
write("v2_blosc_lz4", 2, pyramid(a16, 3), spacing=(1.0, 1.0, 2.0),
      **v2(numcodecs.Blosc(cname="lz4", clevel=5, shuffle=numcodecs.Blosc.SHUFFLE), sep="/"))
write("v2_blosc_zstd_bitshuffle", 2, pyramid(field((48, 64, 72), "|u1"), 2),
      **v2(numcodecs.Blosc(cname="zstd", clevel=3, shuffle=numcodecs.Blosc.BITSHUFFLE)))
write("v2_blosc_blosclz", 2, [field((40, 40, 40), "<i2")],
      **v2(numcodecs.Blosc(cname="blosclz", clevel=5, shuffle=numcodecs.Blosc.NOSHUFFLE)))
write("v2_blosc_zlib", 2, [field((40, 40, 40), "<u2")],
      **v2(numcodecs.Blosc(cname="zlib", clevel=5, shuffle=numcodecs.Blosc.SHUFFLE)))
write("v2_zstd_be_int16", 2, pyramid(field((64, 48, 40), ">i2"), 2), **v2(numcodecs.Zstd(level=3), sep="/"))
write("v2_gzip_float32", 2, pyramid(field((40, 64, 64), "<f4"), 2), **v2(numcodecs.GZip(level=5)))
write("v2_zlib_be_float32", 2, [field((33, 35, 37), ">f4")], **v2(numcodecs.Zlib(level=5), chunks=(16, 16, 16)))
write("v2_raw", 2, [field((30, 30, 30), "|u1")], **v2(None, chunks=(16, 16, 16)))
# Channels and time: tczyx, channel chunks of 2, select c=1, t=1.
tc = np.stack([np.stack([field((32, 40, 48), "<u2") for _ in range(3)]) for _ in range(2)])
write("v2_tczyx", 2, [tc], names="tczyx", sel=(1, 1),
      **v2(numcodecs.Blosc(cname="lz4"), chunks=(1, 2, 16, 32, 32)))
# Missing chunks: only part written; the rest is the fill value.
p = write("v2_missing", 2, [np.full((40, 40, 40), 7, "<u2")], **v2(numcodecs.Zstd(), chunks=(16, 16, 16), fill_value=7))
g = zarr.open_group(p, mode="r+")
g["0"][0:16, 0:16, 0:16] = field((16, 16, 16), "<u2")
ref = np.full((40, 40, 40), 7, "<u2")
ref[0:16, 0:16, 0:16] = g["0"][0:16, 0:16, 0:16]
ref.tofile(os.path.join(out, "v2_missing.L0.raw"))
# Thin planes: chunks of one z-slice.
write("v2_planes", 2, pyramid(field((24, 96, 80), "<u2"), 2), **v2(numcodecs.Blosc(cname="lz4"), chunks=(1, 96, 80)))

# One level larger than a brick: gridleap builds the coarser levels itself.
write("v2_single_big", 2, [field((40, 72, 130), "|u1")], spacing=(1.0, 1.0, 1.5), **v2(numcodecs.Zstd()))

# Zarr v3 (NGFF 0.5): codecs, sharding with crc32c index, transpose, big endian.
write("v3_zstd", 3, pyramid(a16, 3), chunks=(32, 32, 32), compressors=ZstdCodec(level=3))
write("v3_sharded", 3, pyramid(field((96, 80, 72), "<u2"), 2), chunks=(16, 16, 16), shards=(32, 32, 32),
      compressors=BloscCodec(cname="lz4", shuffle="shuffle"), spacing=(0.5, 0.5, 1.0))
write("v3_sharded_gzip_f32", 3, [field((64, 64, 64), "<f4")], chunks=(16, 16, 16), shards=(64, 64, 64),
      compressors=GzipCodec(level=5))
write("v3_transpose_be", 3, [field((40, 48, 56), "<i2")], chunks=(16, 32, 16), serializer=BytesCodec(endian="big"),
      filters=[TransposeCodec(order=(2, 0, 1))], compressors=[ZstdCodec(level=1), Crc32cCodec()])
write("v3_raw_uint8", 3, [field((30, 40, 50), "|u1")], chunks=(16, 16, 16), compressors=None)
# Missing inner chunks and a missing shard.
p = write("v3_sharded_missing", 3, [np.zeros((64, 64, 64), "<u2")], chunks=(16, 16, 16), shards=(32, 32, 32),
          compressors=ZstdCodec(), fill_value=0)
g = zarr.open_group(p, mode="r+")
part = field((16, 16, 48), "<u2")
g["0"][0:16, 0:16, 0:48] = part
ref = np.zeros((64, 64, 64), "<u2")
ref[0:16, 0:16, 0:48] = part
ref.tofile(os.path.join(out, "v3_sharded_missing.L0.raw"))
# A pyramid that halves only x and y (z already coarse), as microscopy stacks bring.
write("v3_xy_pyramid", 3, pyramid(field((16, 128, 128), "<u2"), 3, axes=(1, 2)), chunks=(16, 32, 32),
      compressors=ZstdCodec(), spacing=(8.0, 1.0, 1.0))

# ome-zarr-py with its own pyramid.
try:
    from ome_zarr.io import parse_url
    from ome_zarr.writer import write_image
    path = os.path.join(out, "omezarrpy.ome.zarr")
    img = field((64, 64, 64), "<u2")
    store = parse_url(path, mode="w").store
    root = zarr.group(store=store)
    write_image(image=img, group=root, axes="zyx", storage_options=dict(chunks=(32, 32, 32)))
    img.tofile(os.path.join(out, "omezarrpy.L0.raw"))
    cases.append({"name": "omezarrpy", "spec": os.path.relpath(path, out), "dtype": "uint16", "spacing": [1.0, 1.0, 1.0],
                  "levels": [{"raw": "omezarrpy.L0.raw", "dims": [64, 64, 64]}]})
except ImportError as e:
    print("ome-zarr-py missing:", e, file=sys.stderr)
    raise

# Bad inputs: the C++ test expects an Error whose message contains `expect`.
def bad_case(name, expect):
    bad.append({"name": name, "spec": name + ".ome.zarr", "expect": expect})


g = zarr.open_group(os.path.join(out, "bad_no_multiscales.ome.zarr"), mode="w", zarr_format=2)
g.create_array("0", shape=(8, 8, 8), dtype="u1", chunks=(8, 8, 8))
bad_case("bad_no_multiscales", "multiscales")
p = write("bad_shapes", 2, [field((32, 32, 32), "|u1"), field((40, 16, 16), "|u1")], **v2(None, chunks=(16, 16, 16)))
bad_case("bad_shapes", "contradicts")
# Level 1 has half the voxels but claims level 0's voxel size: it would cover half the box.
p = write("bad_scale", 2, [field((32, 32, 32), "|u1"), field((16, 16, 16), "|u1")], **v2(None, chunks=(16, 16, 16)))
attrs = json.load(open(os.path.join(p, ".zattrs")))
attrs["multiscales"][0]["datasets"][1]["coordinateTransformations"][0]["scale"] = [1.0, 1.0, 1.0]
json.dump(attrs, open(os.path.join(p, ".zattrs"), "w"))
bad_case("bad_scale", "contradicts")
p = write("bad_codec", 2, [field((16, 16, 16), "|u1")], **v2(numcodecs.LZMA(), chunks=(16, 16, 16)))
bad_case("bad_codec", "unknown compressor 'lzma'")
p = write("bad_dtype", 2, [field((16, 16, 16), "<f8")], **v2(None, chunks=(16, 16, 16)))
bad_case("bad_dtype", "'<f8' is not supported")
p = write("bad_dtype3", 3, [field((16, 16, 16), "<i4")], chunks=(16, 16, 16))
bad_case("bad_dtype3", "'int32' is not supported")
p = write("bad_codec3", 3, [field((16, 16, 16), "|u1")], chunks=(16, 16, 16))
meta = json.load(open(os.path.join(p, "0", "zarr.json")))
meta["codecs"].append({"name": "lz5", "configuration": {}})
json.dump(meta, open(os.path.join(p, "0", "zarr.json"), "w"))
bad_case("bad_codec3", "unknown codec 'lz5'")
# Corrupt and truncated chunks: opening works, reading the chunk fails naming it.
for name, how in (("bad_corrupt_chunk", "corrupt"), ("bad_truncated_chunk", "truncate")):
    p = write(name, 2, [field((32, 32, 32), "<u2")], **v2(numcodecs.Blosc(cname="lz4"), chunks=(16, 16, 16)))
    chunk = os.path.join(p, "0", "1.0.1")
    data = open(chunk, "rb").read()
    data = data[: len(data) // 2] if how == "truncate" else data[:16] + bytes(b ^ 0x5A for b in data[16:])
    open(chunk, "wb").write(data)
    bad.append({"name": name, "spec": os.path.relpath(p, out), "expect": "0/1.0.1", "on_read": True})
p = write("bad_truncated_shard", 3, [field((32, 32, 32), "<u2")], chunks=(16, 16, 16), shards=(32, 32, 32),
          compressors=ZstdCodec())
shard = os.path.join(p, "0", "c", "0", "0", "0")
data = open(shard, "rb").read()
open(shard, "wb").write(data[:-100])
bad.append({"name": "bad_truncated_shard", "spec": os.path.relpath(p, out), "expect": "0/c/0/0/0", "on_read": True})

# Drop the bad cases from the good list (write() registers every image).
bad_names = {b["name"] for b in bad}
cases = [c for c in cases if c["name"] not in bad_names]
json.dump({"cases": cases, "bad": bad, "zarr": zarr.__version__}, open(os.path.join(out, "manifest.json"), "w"), indent=1)
