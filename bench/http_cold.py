#!/usr/bin/env python3
"""Cold render of a .glstore over HTTP vs from the local file.

nginx serves the store's folder on a loopback port; tests/store/flaky_http_server.py in front of
it adds --delay-ms to every request (a slow link). Each source gets a fresh
`gridleap bench render` process (an empty host cache: the first frame is cold, the others warm).
Prints JSON: per source the first converged frame, the median warm frame, passes, transport
requests/bytes/retries, and the store's size for comparison with the bytes fetched. With --reps N
the two sources take turns N times: the ratios are the medians of each turn's ratios, and
`local`/`http` are the turn whose cold ratio is that median (all turns under `reps`).

  python3 bench/http_cold.py --gridleap build/release/server/cli/gridleap \\
      --store data/stores/mni152_t1.glstore --size 1920x1080 --delay-ms 20
"""
import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_port(port, proc, seconds=15):
    end = time.time() + seconds
    while time.time() < end:
        if proc.poll() is not None:
            raise SystemExit(f"http_cold.py: a helper server exited with {proc.returncode}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            time.sleep(0.05)
    raise SystemExit(f"http_cold.py: nothing listens on port {port} after {seconds} s")


def start_nginx(root, tmp):
    port = free_port()
    conf = os.path.join(tmp, "nginx.conf")
    temps = "".join(f"  {k}_temp_path {tmp}/{k};\n" for k in ("client_body", "proxy", "fastcgi", "uwsgi", "scgi"))
    with open(conf, "w") as f:
        f.write(f"daemon off;\nmaster_process off;\nworker_processes 1;\nerror_log {tmp}/error.log;\n"
                f"pid {tmp}/nginx.pid;\nevents {{ worker_connections 256; }}\nhttp {{\n  access_log off;\n"
                f"{temps}  server {{ listen 127.0.0.1:{port}; root {root}; }}\n}}\n")
    p = subprocess.Popen(["nginx", "-p", tmp, "-c", conf, "-e", f"{tmp}/error.log"])
    wait_port(port, p)
    return p, port


def bench(gridleap, source, a):
    cmd = [gridleap, "bench", "render", "--source", source, "--size", a.size, "--engine", a.engine,
           "--frames", str(a.frames), "--scenario", "rotation"]
    t0 = time.time()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    wall = time.time() - t0
    j = json.loads(out)
    s = j["scenarios"][0]["summary"]
    return {"source": source, "process_wall_s": round(wall, 3), "open_ms": j["open_ms"],
            "first_converged_ms": s["first_converged_ms"], "median_warm_frame_ms": s["median_warm_frame_ms"],
            "median_passes": s["median_passes"], "all_converged": j["all_converged"],
            "cache_misses": j["cache"]["misses"], "transport": j.get("transport", {}),
            "peak_rss_mb": j["peak_rss_mb"]}


def folder_bytes(path):
    if os.path.isfile(path):
        return os.path.getsize(path)
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gridleap", required=True)
    ap.add_argument("--store", required=True)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--engine", default="vulkan", choices=["vulkan", "reference"])
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--delay-ms", type=float, default=20)
    ap.add_argument("--reps", type=int, default=1, help="turns of the two sources (medians of their ratios)")
    ap.add_argument("--as-zarr", metavar="ARGS", default=None,
                    help="serve the store exported to OME-Zarr with these `gridleap export` options instead")
    a = ap.parse_args()
    store = os.path.abspath(a.store)
    with tempfile.TemporaryDirectory(prefix="gridleap-http-cold-") as tmp:
        if a.as_zarr is not None:
            image = os.path.join(tmp, "img", os.path.splitext(os.path.basename(store))[0] + ".ome.zarr")
            os.makedirs(os.path.dirname(image))
            subprocess.run([a.gridleap, "export", store, "-o", image, *a.as_zarr.split()], check=True,
                           stdout=subprocess.DEVNULL)
            store = image
        served_bytes = folder_bytes(store)
        nginx, nport = start_nginx(os.path.dirname(store), tmp)
        pport = free_port()
        proxy = subprocess.Popen([sys.executable, os.path.join(ROOT, "tests/store/flaky_http_server.py"),
                                  "--upstream", f"http://127.0.0.1:{nport}", "--port", str(pport),
                                  "--delay-ms", str(a.delay_ms)])
        try:
            wait_port(pport, proxy)
            reps = []
            for _ in range(max(1, a.reps)):
                local = bench(a.gridleap, store, a)
                remote = bench(a.gridleap, f"http://127.0.0.1:{pport}/{os.path.basename(store)}", a)
                reps.append({"local": local, "http": remote,
                             "cold_ratio": round(remote["first_converged_ms"] / local["first_converged_ms"], 3),
                             "warm_ratio": round(remote["median_warm_frame_ms"] /
                                                 max(local["median_warm_frame_ms"], 1e-9), 3)})
        finally:
            proxy.terminate()
            nginx.terminate()
            proxy.wait(10)
            nginx.wait(10)
    mid = sorted(reps, key=lambda r: r["cold_ratio"])[len(reps) // 2]
    print(json.dumps({
        "store": a.store, "served": "OME-Zarr (" + a.as_zarr + ")" if a.as_zarr is not None else "the store",
        "store_bytes": served_bytes, "size": a.size, "engine": a.engine,
        "delay_ms_per_request": a.delay_ms, "local": mid["local"], "http": mid["http"],
        "cold_ratio": statistics.median(r["cold_ratio"] for r in reps),
        "warm_ratio": statistics.median(r["warm_ratio"] for r in reps),
        "reps": reps,
    }, indent=1))


if __name__ == "__main__":
    main()
