#!/usr/bin/env python3
"""The scale line of OME-Zarr read in place: the Mandelbulb at --size^3 exported to OME-Zarr v3,
sharded (`gridleap export`, once, kept in --work), served by nginx on a loopback port, and one
converged frame rendered from its URL by a fresh `gridleap bench render` process (cold host
cache, bounded pool and cache). Prints JSON: the export's time and bytes, the frame's timings,
passes, transport figures and gridleap's peak RSS against the 2 GiB bound.

  nice -n 10 python3 bench/zarr_scale.py --gridleap build/release/server/cli/gridleap \\
      --size 2048 --frame 1920x1080 --work build/bench-zarr-scale
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from http_cold import start_nginx  # noqa: E402  (one nginx set-up for the HTTP benches)


def folder_bytes(path):
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gridleap", required=True)
    ap.add_argument("--size", type=int, default=2048, help="Mandelbulb edge in voxels")
    ap.add_argument("--frame", default="1920x1080")
    ap.add_argument("--engine", default="vulkan", choices=["vulkan", "reference"])
    ap.add_argument("--chunk", type=int, default=64)
    ap.add_argument("--shard", type=int, default=512)
    ap.add_argument("--cache-mb", type=int, default=512)
    ap.add_argument("--pool-mb", type=int, default=768)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--work", default="build/bench-zarr-scale", help="keeps the export between runs")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    name = f"mandelbulb_{a.size}_c{a.chunk}_s{a.shard}.ome.zarr"
    image = os.path.join(os.path.abspath(a.work), name)
    export = {"reused": os.path.isdir(image)}
    if not export["reused"]:
        t0 = time.time()
        subprocess.run([a.gridleap, "export", f"procedural:mandelbulb?size={a.size}", "-o", image,
                        "--zarr-version", "3", "--chunk", str(a.chunk), "--shard", str(a.shard)],
                       check=True, stdout=subprocess.DEVNULL)
        export["seconds"] = round(time.time() - t0, 1)
    export["bytes"] = folder_bytes(image)
    export["voxels_level0"] = a.size ** 3
    with tempfile.TemporaryDirectory(prefix="gridleap-zarr-scale-") as tmp:
        nginx, port = start_nginx(os.path.dirname(image), tmp)
        try:
            url = f"http://127.0.0.1:{port}/{name}"
            cmd = [a.gridleap, "bench", "render", "--source", url, "--size", a.frame, "--engine", a.engine,
                   "--frames", "1", "--scenario", "rotation", "--cache-mb", str(a.cache_mb),
                   "--pool-mb", str(a.pool_mb), "--threads", str(a.threads)]
            t0 = time.time()
            j = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
            wall = time.time() - t0
        finally:
            nginx.terminate()
            nginx.wait(10)
    s = j["scenarios"][0]["summary"]
    rss = j["peak_rss_mb"]
    print(json.dumps({
        "source": f"procedural:mandelbulb?size={a.size} -> OME-Zarr v3, chunk {a.chunk}, shard {a.shard}, over HTTP (nginx)",
        "export": export, "frame": a.frame, "engine": a.engine, "process_wall_s": round(wall, 1),
        "open_ms": j["open_ms"], "first_converged_ms": s["first_converged_ms"], "passes": s["median_passes"],
        "all_converged": j["all_converged"], "transport": j.get("transport", {}), "cache": j["cache"],
        "peak_rss_mb": rss, "rss_under_2gib": rss < 2048,
    }, indent=1))


if __name__ == "__main__":
    main()
