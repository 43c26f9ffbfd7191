"""Reads OME-Zarr images with zarr-python and writes each level's array (raw, x fastest, host
byte order) as IMAGE.dump.L<n>.raw and its metadata as IMAGE.json, so the C++ tests check that
what gridleap exports is what zarr-python (and ome-zarr-py's reader) read. Usage: zarr_dump.py [+]IMAGE..."""
import json
import sys

import numpy as np
import zarr
from ome_zarr.io import parse_url
from ome_zarr.reader import Reader

for arg in sys.argv[1:]:
    # "+IMAGE": also read it with ome-zarr-py (slow: kept to a few images).
    image, check_ome = (arg[1:], True) if arg.startswith("+") else (arg, False)
    g = zarr.open_group(image, mode="r")
    attrs = dict(g.attrs)
    ms = attrs["ome"]["multiscales"] if "ome" in attrs else attrs["multiscales"]
    # ome-zarr-py's reader must find the same pyramid.
    pyramid = list(Reader(parse_url(image))())[0].data if check_ome else None
    same = not check_ome or len(pyramid) == len(ms[0]["datasets"])
    for L, d in enumerate(ms[0]["datasets"]):
        a = g[d["path"]][...]
        same = same and (not check_ome or np.array_equal(np.asarray(pyramid[L]), a))
        a.astype(a.dtype.newbyteorder("=")).tofile(f"{image}.dump.L{L}.raw")
    with open(image + ".json", "w") as f:
        json.dump({"multiscales": ms, "zarr_format": g.metadata.zarr_format, "ome_zarr_py_agrees": bool(same)}, f)
