"""The Python client against a server on the default engine (Vulkan; a session's cold frame
starts with a preview pass): its pictures as the reference engine's server draws the same scenes,
compared over the pixels the volume covers (about 65 dB on lavapipe: at these sizes the level rule
picks the finest level, so the engines differ in arithmetic only)."""
import numpy as np

import gridleap

CAM = {"eye": [1.2, 0.5, 1.9], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y": 30}


def covered_psnr(a, b):
    assert a.shape == b.shape
    covered = (a.max(axis=2) > 0) | (b.max(axis=2) > 0)
    assert covered.mean() > 0.05, "the volume hardly shows"
    d = a[covered].astype(float) - b[covered].astype(float)
    mse = (d * d).mean()
    db = float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)
    print("%.1f dB over %.1f %% of the pixels" % (db, 100 * covered.mean()))
    return db


def test_render_matches_the_reference_engine(vulkan_server, server):
    v, r = gridleap.Client(vulkan_server.url), gridleap.Client(server.url)
    for ds in ("marschner-lobb", "mandelbulb"):
        got = v.render(ds, camera=CAM, size=(64, 48))
        assert v.last_stats["converged"] is True
        assert covered_psnr(got, r.render(ds, camera=CAM, size=(64, 48))) >= 50, ds


def test_stream_refines_to_the_reference_picture(vulkan_server, server):
    r = gridleap.Client(server.url)
    with gridleap.Client(vulkan_server.url).stream("mandelbulb", size=(80, 60)) as s:
        frames = []
        while not frames or not frames[-1].converged:
            frames.append(s.next_frame())
        assert [f.pass_ for f in frames] == sorted(set(f.pass_ for f in frames)), "passes of one frame must grow"
        assert frames[-1].image.shape == (60, 80, 3) and frames[-1].codec == "png"
        assert covered_psnr(frames[-1].image, r.render("mandelbulb", size=(80, 60))) >= 50
        i = s.set_camera(CAM)
        f = s.wait_converged(input=i)
        assert covered_psnr(f.image, r.render("mandelbulb", camera=CAM, size=(80, 60))) >= 50
