"""Starts real `gridleap serve` processes on free loopback ports for the tests (small procedural
datasets): one on the reference engine, one on the default engine (Vulkan, with its preview)."""
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "client" / "python"))


def gridleap_bin():
    env = os.environ.get("GRIDLEAP_BIN")
    if env:
        return env
    for sub in ("debug-asan", "release", "dev", "rel"):
        p = ROOT / "build" / sub / "server" / "cli" / "gridleap"
        if p.exists():
            return str(p)
    pytest.fail("no gridleap binary: build it or set GRIDLEAP_BIN")


class Served:
    def __init__(self, *extra, engine="reference"):
        cmd = [gridleap_bin(), "serve", "--listen", "127.0.0.1:0", "--engine", engine,
               "--threads", "2", "--pool-mb", "64", "--cache-mb", "64",
               "--procedural", "procedural:marschner-lobb?size=32",
               "--procedural", "procedural:mandelbulb?size=48", *extra]
        env = dict(os.environ, ASAN_OPTIONS=os.environ.get("ASAN_OPTIONS", "detect_leaks=0"))
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        line = self.proc.stdout.readline()
        if "listening on" not in line:
            self.proc.kill()
            raise RuntimeError("server did not start: " + line + self.proc.stderr.read())
        self.url = line.split("listening on ")[1].split()[0]

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise


@pytest.fixture(scope="session")
def server():
    s = Served()
    yield s
    s.stop()
    assert s.proc.returncode == 0, s.proc.stderr.read()


@pytest.fixture(scope="session")
def token_server():
    s = Served("--token", "py-secret")
    yield s
    s.stop()


@pytest.fixture(scope="session")
def vulkan_server():
    try:
        s = Served(engine="vulkan")
    except RuntimeError as e:
        if "vulkan: no " in str(e):
            pytest.skip("the Vulkan engine cannot run here: " + str(e))
        raise
    yield s
    s.stop()
    assert s.proc.returncode == 0, s.proc.stderr.read()
