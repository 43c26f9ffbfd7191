"""Python client of the gridleap render server.

``Client(url, token=None)`` lists datasets, renders single converged frames to numpy arrays, and
opens progressive streams (``Client.stream``) whose frames arrive as numpy arrays with their
metadata. Renders and streams take the modes of the rendering model (mode, iso, clip, crop,
jitter; slice for renders); movies run as server jobs (``Client.movie``). Images and frames show
themselves inline in Jupyter; ``gridleap.widget.StreamWidget`` is a live view of a stream.
"""
import io
import json
import time
import zipfile
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass, field

import numpy as np
import websocket
from PIL import Image as PILImage

from .frame import FLAG_CONVERGED, FLAG_MOVING, FrameError, FrameHeader, decode_frame

__all__ = ["Client", "Stream", "Frame", "Image", "ServerError", "FrameError", "FrameHeader", "decode_frame",
           "mode_fields"]
__version__ = "0.1.0"


class ServerError(RuntimeError):
    """An HTTP error answer or a stream ``error`` message: ``status`` / ``code`` and the reason."""

    def __init__(self, message, status=None, code=None):
        super().__init__(message)
        self.status = status
        self.code = code


def _decode_image(payload):
    with PILImage.open(io.BytesIO(payload)) as im:
        return np.asarray(im.convert("RGB"))


def _png(rgb):
    buf = io.BytesIO()
    PILImage.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


class Image(np.ndarray):
    """A rendered picture: a height x width x 3 uint8 array that Jupyter shows inline
    (``_repr_png_``); ``stats`` holds the render's stats."""

    def __new__(cls, rgb, stats=None, png=None):
        obj = np.asarray(rgb).view(cls)
        obj.stats = stats or {}
        obj._png = png
        return obj

    def __array_finalize__(self, obj):
        self.stats = getattr(obj, "stats", {})
        self._png = None  # a view or a computed array is another picture

    def _repr_png_(self):
        if self.ndim != 3 or self.shape[2] not in (3, 4):
            return None
        return self._png if self._png is not None else _png(np.asarray(self))


def _number(x):
    """x as a float where it is one (numpy scalars too), else as given for the server to refuse."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return x


def mode_fields(mode=None, iso=None, clip=None, crop=None, jitter=None, slice=None):
    """The rendering model's mode fields (sections 8-11) as the server's JSON takes them, only
    those given: mode "dvr"|"mip"|"minip"|"iso"; iso in data units; clip a list of planes, each
    {"normal": [x, y, z], "offset": d} or (nx, ny, nz, d), keeping n.p <= d; crop
    (u0x, u0y, u0z, u1x, u1y, u1z) in texture coordinates; jitter a bool; slice
    {"origin", "right", "up", "width"} in world space."""
    out = {}
    if mode is not None:
        out["mode"] = str(mode)
    if iso is not None:
        out["iso"] = _number(iso)
    if clip is not None:
        planes = []
        for c in clip:
            if isinstance(c, dict):
                # Numbers made JSON's, a missing field left missing: the server's one parser
                # judges a plane (its errors name the field).
                plane = dict(c)
                if "normal" in plane:
                    plane["normal"] = [_number(v) for v in plane["normal"]]
                if "offset" in plane:
                    plane["offset"] = _number(plane["offset"])
                planes.append(plane)
            else:
                nx, ny, nz, d = c
                planes.append({"normal": [float(nx), float(ny), float(nz)], "offset": float(d)})
        out["clip"] = planes
    if crop is not None:
        out["crop"] = [float(u) for u in crop]
    if jitter is not None:
        out["jitter"] = bool(jitter)
    if slice is not None:
        out["slice"] = {"origin": [float(v) for v in slice["origin"]], "right": [float(v) for v in slice["right"]],
                        "up": [float(v) for v in slice["up"]], "width": float(slice["width"])}
    return out


@dataclass
class Frame:
    """One streamed picture: ``image`` is height x width x 3 uint8 (RGB, row 0 at the top)."""

    image: np.ndarray
    header: FrameHeader
    stats: dict = field(default_factory=dict)
    payload: bytes = b""  # the encoded picture as it came (PNG or JPEG)

    def _repr_png_(self):
        return self.payload if self.codec == "png" and self.payload else _png(self.image)

    seq = property(lambda self: self.header.seq)
    input = property(lambda self: self.header.input)
    pass_ = property(lambda self: self.header.pass_)
    converged = property(lambda self: self.header.converged)
    moving = property(lambda self: self.header.moving)
    width = property(lambda self: self.header.width)
    height = property(lambda self: self.header.height)
    codec = property(lambda self: self.header.codec)
    server_time_us = property(lambda self: self.header.server_time_us)


class Client:
    def __init__(self, url="http://127.0.0.1:8080", token=None, timeout=120):
        self.url = url.rstrip("/")
        self.token = token
        self.timeout = timeout
        self.last_stats = None

    def _headers(self, extra=None):
        h = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        h.update(extra or {})
        return h

    def _request(self, method, path, body=None):
        data = None if body is None else json.dumps(body).encode()
        headers = self._headers({"Content-Type": "application/json"} if data is not None else None)
        req = urllib.request.Request(self.url + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as r:
                return r.read(), dict(r.headers)
        except urllib.error.HTTPError as e:
            text = e.read().decode(errors="replace")
            try:
                err = json.loads(text)["error"]
                raise ServerError(f"HTTP {e.code}: {err['message']}", e.code, err.get("code")) from None
            except (ValueError, KeyError, TypeError):
                raise ServerError(f"HTTP {e.code}: {text}", e.code) from None

    def _json(self, path):
        body, _ = self._request("GET", path)
        return json.loads(body)

    def datasets(self):
        """The catalog: one dict per dataset (id, dims, dtype, spacing, levels, value_range)."""
        return self._json("/api/v1/datasets")

    def dataset(self, dataset_id):
        return self._json(f"/api/v1/datasets/{urllib.parse.quote(dataset_id)}")

    def histogram(self, dataset_id, bins=256):
        return self._json(f"/api/v1/datasets/{urllib.parse.quote(dataset_id)}/histogram?bins={int(bins)}")

    def render_bytes(self, dataset, camera=None, tf=None, size=(512, 512), format="png", quality=90,
                     full_res=False, shading=False, mode=None, iso=None, clip=None, crop=None, jitter=None,
                     slice=None, **params):
        """POST /api/v1/render: (encoded image bytes, stats dict). mode, iso, clip, crop, jitter
        and slice as ``mode_fields`` takes them; other keywords go into the body as they are."""
        body = {"dataset": dataset, "width": int(size[0]), "height": int(size[1]), "format": format,
                "quality": int(quality), "full_res": bool(full_res), "shading": bool(shading),
                **mode_fields(mode, iso, clip, crop, jitter, slice), **params}
        if camera is not None:
            body["camera"] = camera
        if tf is not None:
            body["tf"] = tf
        data, headers = self._request("POST", "/api/v1/render", body)
        stats = json.loads(headers.get("X-Gridleap-Stats", "{}"))
        self.last_stats = stats
        return data, stats

    def render(self, dataset, camera=None, tf=None, size=(512, 512), format="png", **kw):
        """One converged frame as an ``Image`` (a numpy array, height x width x 3 uint8, shown
        inline in Jupyter) for png and jpeg; keywords as render_bytes takes them. For exr use
        render_bytes (no EXR decoder is assumed on the client)."""
        if format == "exr":
            raise ValueError("render(format='exr'): use render_bytes and an EXR reader")
        data, stats = self.render_bytes(dataset, camera=camera, tf=tf, size=size, format=format, **kw)
        return Image(_decode_image(data), stats, data if format == "png" else None)

    def stream(self, dataset, size=(256, 256), dpr=1.0, mode=None, iso=None, clip=None, crop=None, jitter=None,
               **options):
        """A progressive stream on a dataset; options as the ``options`` message takes them
        (shading, quality={'moving': q, 'still': q}, still_format, moving_scale, moving_passes,
        settle_ms, preview) and the mode fields (mode, iso, clip, crop, jitter) as
        ``mode_fields`` takes them."""
        return Stream(self, dataset, size, dpr, {**options, **mode_fields(mode, iso, clip, crop, jitter)})

    def movie(self, job, poll=0.25, timeout=None):
        """Runs a batch job (proto/batch-job.schema.json, the dataset by its catalog id) on the
        server: POST /api/v1/jobs, polls its progress, and returns {frame name: PNG or EXR
        bytes} from its frames.zip."""
        body, _ = self._request("POST", "/api/v1/jobs", job)
        st = json.loads(body)
        deadline = time.monotonic() + (timeout or self.timeout)
        while st["state"] in ("queued", "running"):
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {st['id']}: {st['frames_done']}/{st['frames_total']} frames after the timeout")
            time.sleep(poll)
            st = self._json(f"/api/v1/jobs/{st['id']}")
        self.last_job = st
        if st["state"] != "done":
            raise ServerError(f"job {st['id']} failed: {st.get('error', st['state'])}")
        data, _ = self._request("GET", f"/api/v1/jobs/{st['id']}/frames.zip")
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            return {n: z.read(n) for n in sorted(z.namelist())}


class Stream:
    """A WebSocket stream session. Iterating yields Frames (acknowledged on receipt)."""

    def __init__(self, client, dataset, size, dpr, options):
        ws_url = "ws" + client.url[len("http"):] + "/api/v1/stream"
        self._ws = websocket.create_connection(ws_url, timeout=client.timeout)
        self.timeout = client.timeout
        self._next_id = 1
        self.errors = []
        self.welcome = None
        self.dataset = None
        self._back = []  # messages read ahead (looking for a frame's stats)
        hello = {"type": "hello", "protocol": 1, "client": "gridleap-python"}
        if client.token:
            hello["token"] = client.token
        self._send(hello)
        self.welcome = self._expect("welcome")
        self.set_viewport(size[0], size[1], dpr)
        if options:
            self.set_options(**options)
        self.opened = self.open(dataset)

    def _send(self, m):
        self._ws.send(json.dumps(m))

    def _id(self):
        i = self._next_id
        self._next_id += 1
        return i

    def _recv(self, timeout):
        if self._back:
            return self._back.pop(0)
        self._ws.settimeout(timeout)
        try:
            op, data = self._ws.recv_data()
        except websocket.WebSocketTimeoutException:
            raise TimeoutError("no message from the server within %.1f s" % timeout) from None
        if op == websocket.ABNF.OPCODE_BINARY:
            head, payload = decode_frame(data)
            self._send({"type": "ack", "seq": head.seq})
            return Frame(_decode_image(payload), head, payload=bytes(payload))
        if op == websocket.ABNF.OPCODE_CLOSE:
            raise ConnectionError("the server closed the stream")
        return json.loads(data.decode())

    def _expect(self, mtype):
        deadline = time.monotonic() + self.timeout
        while True:
            m = self._recv(max(0.01, deadline - time.monotonic()))
            if isinstance(m, dict) and m.get("type") == "error":
                self.errors.append(m)
                raise ServerError(f"{m['code']}: {m['message']}", code=m["code"])
            if isinstance(m, dict) and m.get("type") == mtype:
                return m

    def open(self, dataset):
        self._send({"type": "open", "dataset": dataset, "id": self._id()})
        self.dataset = self._expect("opened")["dataset"]
        return self.dataset

    def set_camera(self, camera, moving=False):
        """A new view (the rendering model's camera JSON). Returns the update's id, which the
        frames showing it carry as ``input``."""
        i = self._id()
        self._send({"type": "camera", "camera": camera, "id": i, "moving": bool(moving)})
        return i

    def set_tf(self, tf):
        i = self._id()
        self._send({"type": "tf", "tf": tf, "id": i})
        return i

    def set_viewport(self, width, height, dpr=1.0):
        i = self._id()
        self._send({"type": "viewport", "width": int(width), "height": int(height), "dpr": float(dpr), "id": i})
        return i

    def set_options(self, **options):
        i = self._id()
        self._send({"type": "options", **options, "id": i})
        return i

    def set_modes(self, mode=None, iso=None, clip=None, crop=None, jitter=None):
        """The mode fields (as ``mode_fields`` takes them) in an options message; returns its id."""
        return self.set_options(**mode_fields(mode, iso, clip, crop, jitter))

    def next_frame(self, timeout=None):
        """The next frame, with its stats; raises ServerError on an error message."""
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            m = self._recv(max(0.01, deadline - time.monotonic()))
            if isinstance(m, Frame):
                m.stats = self._stats_for(m, deadline)
                return m
            if m.get("type") == "error":
                self.errors.append(m)
                raise ServerError(f"{m['code']}: {m['message']}", code=m["code"])

    def _stats_for(self, frame, deadline):
        # The server sends each frame's stats right after it.
        try:
            m = self._recv(max(0.01, min(5.0, deadline - time.monotonic())))
        except TimeoutError:
            return {}
        if isinstance(m, dict) and m.get("type") == "stats" and m.get("seq") == frame.seq:
            return m
        self._back.append(m)  # not its stats (they were dropped): keep it for the next read
        return {}

    def wait_converged(self, input=None, timeout=None):
        """Frames until the converged still (of update ``input`` if given)."""
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            f = self.next_frame(max(0.01, deadline - time.monotonic()))
            if f.converged and (input is None or f.input == input):
                return f

    def __iter__(self):
        while True:
            yield self.next_frame()

    def close(self):
        try:
            self._ws.close()
        except Exception:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
