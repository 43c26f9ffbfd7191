"""A live view of a stream session in a Jupyter notebook (ipywidgets): the frames as they
arrive, sliders that orbit and zoom the camera, and a mode selector. A thread reads the stream
and puts each frame's PNG or JPEG bytes into the image widget; the sliders send camera and
options updates on the same stream.

    from gridleap import Client
    from gridleap.widget import StreamWidget
    StreamWidget(Client("http://127.0.0.1:8080"), "mni152_t1")
"""
import math
import threading

import ipywidgets as widgets

from . import ServerError


def orbit_camera(azimuth_deg, elevation_deg, distance, target=(0.0, 0.0, 0.0), fov_y=30.0):
    """The rendering model's camera JSON for an orbit about the y axis (the web client's)."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    back = (math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az))
    eye = [t + distance * b for t, b in zip(target, back)]
    return {"eye": eye, "target": list(target), "up": [0.0, 1.0, 0.0], "fov_y": float(fov_y)}


class StreamWidget(widgets.VBox):
    """``StreamWidget(client, dataset, size=(384, 384), **stream_options)``; ``close()`` ends the
    stream. ``latest`` is the newest Frame, ``converged`` an Event set while it is converged."""

    def __init__(self, client, dataset, size=(384, 384), tf=None, **stream_options):
        self.image = widgets.Image(format="png", width=size[0], height=size[1])
        self.azimuth = widgets.FloatSlider(value=35.0, min=-180.0, max=180.0, step=1.0, description="azimuth")
        self.elevation = widgets.FloatSlider(value=20.0, min=-89.0, max=89.0, step=1.0, description="elevation")
        self.distance = widgets.FloatSlider(value=2.4, min=0.5, max=6.0, step=0.05, description="distance")
        self.mode = widgets.Dropdown(options=["dvr", "mip", "minip"], value=stream_options.get("mode", "dvr"),
                                     description="mode")
        self.status = widgets.Label()
        super().__init__([self.image, widgets.HBox([self.azimuth, self.elevation]),
                          widgets.HBox([self.distance, self.mode]), self.status])
        self.latest = None
        self.converged = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()  # one writer on the stream at a time
        self.stream = client.stream(dataset, size=size, **stream_options)
        if tf is not None:
            self.stream.set_tf(tf)
        self.last_input = self._send_camera()
        for s in (self.azimuth, self.elevation, self.distance):
            s.observe(lambda _change: self._send_camera(), names="value")
        self.mode.observe(lambda change: self._send_mode(change["new"]), names="value")
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def camera(self):
        return orbit_camera(self.azimuth.value, self.elevation.value, self.distance.value)

    def _send_camera(self):
        with self._lock:
            self.converged.clear()
            self.last_input = self.stream.set_camera(self.camera(), moving=False)
            return self.last_input

    def _send_mode(self, mode):
        with self._lock:
            self.converged.clear()
            self.last_input = self.stream.set_modes(mode=mode)

    def _read(self):
        while not self._stop.is_set():
            try:
                f = self.stream.next_frame(timeout=1.0)
            except TimeoutError:
                continue
            except ServerError as e:
                self.status.value = str(e)
                continue
            except Exception as e:  # the stream closed
                if not self._stop.is_set():
                    self.status.value = f"stream ended: {e}"
                return
            self.image.format = f.codec
            self.image.value = f.payload
            self.latest = f
            self.status.value = f"pass {f.pass_}{'  converged' if f.converged else ''}  {f.width}x{f.height}"
            if f.converged and f.input >= self.last_input:
                self.converged.set()

    def wait_converged(self, timeout=60.0):
        """The newest frame once it is the converged still of the newest update."""
        if not self.converged.wait(timeout):
            raise TimeoutError("no converged frame within %.0f s" % timeout)
        return self.latest

    def close(self):
        self._stop.set()
        self.stream.close()
        self._reader.join(5)
        super().close()
