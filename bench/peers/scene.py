"""The scene shared by gridleap and the VTK peers, written from the rendering model
(shared/spec/rendering-model.md): volume placement, cameras of the rotation, TF mapping."""
import json
import math

import numpy as np

DTYPES = {"uint8": np.uint8, "uint16": np.uint16, "int16": np.int16, "float32": np.float32}


def geometry(dims, spacing=(1, 1, 1)):
    """half extents of the world box (largest side 1) and the reference step delta (model 1)."""
    P = [dims[i] * spacing[i] for i in range(3)]
    m = max(P)
    half = [p / (2 * m) for p in P]
    delta = min(2 * half[i] / dims[i] for i in range(3))
    return half, delta


def rotation_cameras(frames, elevation=20.0, distance=2.2, fov_y=30.0):
    """gridleap's rotation scenario (server/batch/bench.cpp): about z, frame 0 from -y."""
    cams = []
    el = math.radians(elevation)
    e1 = (0.0, -1.0, 0.0)  # cross(x, z)
    e2 = (1.0, 0.0, 0.0)   # cross(z, e1)
    for i in range(frames):
        az = math.radians(360.0 * i / frames)
        d = [math.cos(el) * (math.cos(az) * e1[k] + math.sin(az) * e2[k]) for k in range(3)]
        d[2] += math.sin(el)
        cams.append({"eye": [distance * x for x in d], "target": [0, 0, 0], "up": [0, 0, 1],
                     "fov_y": fov_y, "projection": "perspective"})
    return cams


def default_tf():
    """The grey ramp gridleap uses without --tf (core/tf.cpp)."""
    return {"colors": [[0, 0, 0, 0], [1, 1, 1, 1]], "opacity": [[0, 0], [1, 1]]}


def load_tf(path):
    if not path:
        return default_tf()
    with open(path) as f:
        return json.load(f)


def psnr_rgb8(a, b):
    """PSNR in dB over 8-bit RGB arrays (as core psnr_rgb8)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    mse = np.mean((a - b) ** 2)
    return float("inf") if mse == 0 else 10 * math.log10(255.0 ** 2 / mse)
