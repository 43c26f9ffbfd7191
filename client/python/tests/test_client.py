"""The Python client against a live server."""
import numpy as np
import pytest

import gridleap

CAM = {"eye": [1.2, 0.5, 1.9], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y": 30}
HOT = {"colors": [[0, 0, 0, 0], [0.5, 1, 0, 0], [1, 1, 1, 0]], "opacity": [[0, 0], [0.4, 0.1], [1, 1]]}


def test_datasets(server):
    c = gridleap.Client(server.url)
    ids = {d["id"] for d in c.datasets()}
    assert {"marschner-lobb", "mandelbulb"} <= ids
    d = c.dataset("marschner-lobb")
    assert d["dims"] == [32, 32, 32]
    h = c.histogram("marschner-lobb", bins=32)
    assert len(h["counts"]) == 32 and sum(h["counts"]) == h["voxels"]
    with pytest.raises(gridleap.ServerError) as e:
        c.dataset("no-such")
    assert e.value.status == 404


def test_render_numpy(server):
    c = gridleap.Client(server.url)
    img = c.render("marschner-lobb", camera=CAM, size=(48, 32))
    assert img.shape == (32, 48, 3) and img.dtype == np.uint8
    assert (img.max(axis=2) > 0).mean() > 0.05, "blank picture"
    assert c.last_stats["converged"] is True
    jpg = c.render("marschner-lobb", camera=CAM, size=(48, 32), format="jpeg", quality=95)
    assert np.abs(jpg.astype(int) - img.astype(int)).mean() < 8
    other = c.render("marschner-lobb", camera={"eye": [0, 2.4, 0.3]}, size=(48, 32))
    assert not np.array_equal(other, img)
    with pytest.raises(gridleap.ServerError) as e:
        c.render("marschner-lobb", camera={"eye": [0, 0, 0]}, size=(8, 8))
    assert e.value.status == 400 and "coincide" in str(e.value)


def test_stream_converges_to_the_render(server):
    c = gridleap.Client(server.url)
    with c.stream("marschner-lobb", size=(40, 30)) as s:
        assert s.dataset["id"] == "marschner-lobb"
        first = s.next_frame()
        assert first.seq == 1 and first.image.ndim == 3
        i = s.set_camera(CAM)
        f = s.wait_converged(input=i)
        assert f.image.shape == (30, 40, 3) and f.codec == "png"
        assert f.stats.get("converged") is True
        # Two ways to the same picture: the stream's still and the stateless render.
        assert np.array_equal(f.image, c.render("marschner-lobb", camera=CAM, size=(40, 30)))
        j = s.set_tf(HOT)
        g = s.wait_converged(input=j)
        assert not np.array_equal(g.image, f.image)
        k = s.set_viewport(24, 20)
        h = s.wait_converged(input=k)
        assert h.image.shape == (20, 24, 3)


def test_stream_iteration_and_errors(server):
    c = gridleap.Client(server.url)
    with c.stream("mandelbulb", size=(32, 32), settle_ms=0) as s:
        n = 0
        for f in s:
            n += 1
            if f.converged:
                break
        assert n >= 1
        s.set_camera({"eye": [0, 0, 0]})
        with pytest.raises(gridleap.ServerError) as e:
            s.next_frame(timeout=30)
        assert e.value.code == "bad_camera"
        i = s.set_camera(CAM, moving=True)
        f = s.wait_converged(input=i)
        assert f.input == i
    with pytest.raises(gridleap.ServerError):
        c.stream("no-such")


def test_render_modes(server):
    c = gridleap.Client(server.url)
    dvr = c.render("marschner-lobb", camera=CAM, size=(40, 30), full_res=True)
    mip = c.render("marschner-lobb", camera=CAM, size=(40, 30), full_res=True, mode="mip")
    assert not np.array_equal(mip, dvr)
    iso = c.render("marschner-lobb", camera=CAM, size=(40, 30), full_res=True, mode="iso", iso=0.5, jitter=True)
    assert (iso.max(axis=2) > 0).mean() > 0.05, "no surface"
    # A clip plane through the middle keeps the half with x <= 0: the other half goes dark.
    half = c.render("marschner-lobb", size=(40, 30), full_res=True, mode="mip",
                    camera={"eye": [0, 0, 2.5], "up": [0, 1, 0]}, clip=[{"normal": [1, 0, 0], "offset": 0}])
    assert half[:, 24:].max() == 0 and half[:, :16].max() > 0
    sl = c.render("marschner-lobb", size=(32, 32), full_res=True,
                  slice={"origin": [0, 0, 0], "right": [1, 0, 0], "up": [0, 1, 0], "width": 1.0})
    assert sl.shape == (32, 32, 3) and sl.max() > 0
    for kw, field in [({"clip": [{"normal": [0, 0, 0]}]}, "normal"),
                      ({"crop": [0.5, 0, 0, 0.4, 1, 1]}, "crop"),
                      ({"mode": "iso", "iso": "high"}, "iso"),
                      ({"slice": {"origin": [0, 0, 0], "right": [1, 0, 0], "up": [1, 1, 0], "width": 1}}, "slice"),
                      ({"clip": [{"normal": [1, 0, 0]}] * 7}, "clip")]:
        with pytest.raises(gridleap.ServerError) as e:
            c.render("marschner-lobb", camera=CAM, size=(8, 8), **kw)
        assert e.value.status == 400 and field in str(e.value), (kw, str(e.value))


def test_stream_modes_match_the_render(server):
    c = gridleap.Client(server.url)
    with c.stream("marschner-lobb", size=(40, 30), mode="mip") as s:
        i = s.set_camera(CAM)
        f = s.wait_converged(input=i)
        assert np.array_equal(f.image, c.render("marschner-lobb", camera=CAM, size=(40, 30), mode="mip"))
        j = s.set_options(**gridleap.mode_fields(mode="iso", iso=0.5))
        g = s.wait_converged(input=j)
        assert np.array_equal(g.image, c.render("marschner-lobb", camera=CAM, size=(40, 30), mode="iso", iso=0.5))
        s.set_options(clip=[{"normal": [0, 0, 0]}])
        with pytest.raises(gridleap.ServerError) as e:
            s.next_frame(timeout=30)
        assert e.value.code in ("bad_options", "schema") and "normal" in str(e.value)


def test_token(token_server):
    with pytest.raises(gridleap.ServerError) as e:
        gridleap.Client(token_server.url).datasets()
    assert e.value.status == 401
    c = gridleap.Client(token_server.url, token="py-secret")
    assert c.datasets()
    with c.stream("marschner-lobb", size=(16, 16)) as s:
        assert s.wait_converged().converged
    with pytest.raises(gridleap.ServerError) as e:
        gridleap.Client(token_server.url, token="wrong").stream("marschner-lobb")
    assert e.value.code == "unauthorized"
