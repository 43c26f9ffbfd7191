"""What a notebook uses: pictures that show themselves inline, the live stream widget, movies as
server jobs, and the mode fields of rendering-model sections 8-11 in renders and streams. The
expected pictures are the server's HTTP renders of the same scene (one front end checks the
other); the tests of the modes skip themselves while the server's schemas lack those fields."""
import io
import json
import math
import urllib.request

import numpy as np
import pytest
from PIL import Image as PILImage

import gridleap
from gridleap.widget import StreamWidget, orbit_camera

CAM = {"eye": [1.2, 0.5, 1.9], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y": 30}


def decode(png):
    with PILImage.open(io.BytesIO(png)) as im:
        return np.asarray(im.convert("RGB"))


def server_knows(server, *fields):
    with urllib.request.urlopen(server.url + "/proto/schemas/render-request.schema.json", timeout=10) as r:
        props = json.load(r)["properties"]
    return all(f in props for f in fields)


def test_mode_fields_are_the_servers_json():
    p = gridleap.mode_fields(mode="mip", iso=3, clip=[(0, 0, 1, 0.25), {"normal": (1, 0, 0), "offset": -0.1}],
                             crop=(0, 0, 0, 1, 0.5, 1), jitter=1,
                             slice={"origin": (0, 0, 0), "right": (1, 0, 0), "up": (0, 1, 0), "width": 1})
    assert p == {"mode": "mip", "iso": 3.0,
                 "clip": [{"normal": [0.0, 0.0, 1.0], "offset": 0.25}, {"normal": [1.0, 0.0, 0.0], "offset": -0.1}],
                 "crop": [0.0, 0.0, 0.0, 1.0, 0.5, 1.0], "jitter": True,
                 "slice": {"origin": [0.0, 0.0, 0.0], "right": [1.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "width": 1.0}}
    assert json.loads(json.dumps(p)) == p
    assert gridleap.mode_fields() == {}


def test_render_and_frames_show_inline(server):
    c = gridleap.Client(server.url)
    img = c.render("marschner-lobb", camera=CAM, size=(40, 24))
    assert isinstance(img, np.ndarray) and img.shape == (24, 40, 3)
    assert np.array_equal(decode(img._repr_png_()), img)
    assert img.stats["converged"] is True
    # A computed array is another picture: its PNG is made from its own pixels.
    dim = img // 2
    assert np.array_equal(decode(dim._repr_png_()), np.asarray(img) // 2)
    with c.stream("marschner-lobb", size=(40, 24)) as s:
        f = s.wait_converged(s.set_camera(CAM))
    assert f.codec == "png"
    assert np.array_equal(decode(f._repr_png_()), f.image)
    assert np.array_equal(f.image, img)


def test_stream_widget_shows_the_session_and_follows_its_sliders(server):
    c = gridleap.Client(server.url)
    w = StreamWidget(c, "marschner-lobb", size=(48, 32))
    try:
        f = w.wait_converged(120)
        assert w.image.value == f.payload and w.image.format == "png"
        want = c.render("marschner-lobb", camera=orbit_camera(35, 20, 2.4), size=(48, 32))
        assert np.array_equal(decode(w.image.value), want)
        w.azimuth.value = 120.0
        g = w.wait_converged(120)
        assert g.input > f.input
        assert np.array_equal(decode(w.image.value), c.render("marschner-lobb", camera=orbit_camera(120, 20, 2.4),
                                                               size=(48, 32)))
        assert not np.array_equal(decode(w.image.value), want)
    finally:
        w.close()


def test_movie_is_an_orbit_rendered_by_the_server(server):
    c = gridleap.Client(server.url)
    job = {"dataset": "marschner-lobb", "width": 32, "height": 24, "format": "png",
           "camera_path": {"orbit": {"frames": 3, "axis": [0, 1, 0], "start": 10, "elevation": 20, "distance": 2.4}}}
    frames = c.movie(job)
    assert list(frames) == ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    assert c.last_job["frames_done"] == 3
    for i, name in enumerate(frames):
        want = c.render("marschner-lobb", camera=orbit_camera(10 + 120 * i, 20, 2.4), size=(32, 24))
        got = decode(frames[name])
        err = np.mean((got.astype(float) - want.astype(float)) ** 2)
        assert err == 0 or 10 * math.log10(255**2 / err) >= 40, f"{name}: {err}"
    with pytest.raises(gridleap.ServerError) as e:
        c.movie({**job, "width": 0})
    assert e.value.status == 400 and "width" in str(e.value)


def test_modes_reach_renders_and_streams(server):
    if not server_knows(server, "mode", "iso", "clip", "crop", "jitter", "slice"):
        pytest.skip("needs the server of rendering-model sections 8-11 (its render schema lacks the mode fields)")
    c = gridleap.Client(server.url)
    dvr = c.render("marschner-lobb", camera=CAM, size=(40, 24))
    mip = c.render("marschner-lobb", camera=CAM, size=(40, 24), mode="mip", jitter=True)
    assert not np.array_equal(mip, dvr)
    clipped = c.render("marschner-lobb", camera=CAM, size=(40, 24), mode="mip", jitter=True, clip=[(0, 1, 0, 0.0)])
    assert not np.array_equal(clipped, mip)
    cropped = c.render("marschner-lobb", camera=CAM, size=(40, 24), crop=(0, 0, 0, 0.5, 1, 1))
    assert not np.array_equal(cropped, dvr)
    iso = c.render("marschner-lobb", camera=CAM, size=(40, 24), mode="iso", iso=0.5)
    assert (iso.max(axis=2) > 0).mean() > 0.05
    sl = c.render("marschner-lobb", size=(32, 32),
                  slice={"origin": [0, 0, 0], "right": [1, 0, 0], "up": [0, 1, 0], "width": 1.0})
    assert sl.shape == (32, 32, 3) and sl.max() > 0
    # The stream takes the same fields and converges to the same picture.
    with c.stream("marschner-lobb", size=(40, 24), mode="mip", jitter=True) as s:
        f = s.wait_converged(s.set_camera(CAM))
        assert np.array_equal(f.image, mip)
        s.set_modes(clip=[(0, 1, 0, 0.0)])
        f = s.wait_converged(s.set_camera(CAM))
        assert np.array_equal(f.image, clipped)
    with pytest.raises(gridleap.ServerError) as e:
        c.render("marschner-lobb", size=(8, 8), clip=[(0, 0, 0, 1)])
    assert e.value.status == 400 and "clip" in str(e.value)
