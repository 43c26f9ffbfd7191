#!/usr/bin/env python3
"""Soak: S stream sessions x N updates each against one `gridleap serve` (the Vulkan engine by
default), sampling the server process's resident memory, open file descriptors and threads
over time. Prints one JSON object: the samples (thinned), the figures at warm-up and at the end,
errors, and whether memory, descriptors and threads stayed flat.

Each session sends camera updates (moving, as a drag does) and reads frames until one shows the
update; every 50th update is a still whose converged frame it waits for, every 100th a TF edit,
every 250th a viewport change. "Flat": after the first quarter of the run (warm-up: pools,
caches and encoders filling), the largest RSS of the last quarter is within 5 % (+ 8 MiB) of the
largest of the second quarter and grows by less than 1 KiB per update (least squares after the
warm-up), and descriptors and threads never exceed their warm-up maxima.

  build/venv-python/bin/python bench/soak.py [--sessions 8] [--updates 1000] [--engine vulkan]
"""
import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import threading
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "client" / "python"))
import gridleap  # noqa: E402


def proc_figures(pid):
    f = {}
    with open(f"/proc/{pid}/status") as s:
        for line in s:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM"):
                f[k] = int(v.split()[0]) * 1024
            elif k == "Threads":
                f[k] = int(v)
    f["fds"] = len(os.listdir(f"/proc/{pid}/fd"))
    return f


def session(url, k, args, errors, counts):
    c = gridleap.Client(url, timeout=300)
    dataset = ("mandelbulb", "marschner-lobb")[k % 2]
    w, h = args.size
    tfs = [None, {"colors": [[0, 0, 0, 0], [0.5, 1, 0.3, 0], [1, 1, 1, 0.2]],
                  "opacity": [[0, 0], [0.4, 0.05], [1, 0.8]]}]
    try:
        with c.stream(dataset, size=(w, h)) as s:
            s.wait_converged()
            for i in range(1, args.updates + 1):
                a = 0.37 * k + 0.02 * i
                cam = {"eye": [2.3 * math.sin(a), 0.6 * math.sin(0.3 * a), 2.3 * math.cos(a)]}
                try:
                    if i % 250 == 0:
                        w2, h2 = (w, h) if (i // 250) % 2 == 0 else (w + 16, h + 8)
                        uid = s.set_viewport(w2, h2)
                    elif i % 100 == 0 and tfs[(i // 100) % 2] is not None:
                        uid = s.set_tf(tfs[(i // 100) % 2])
                    else:
                        uid = s.set_camera(cam, moving=i % 50 != 0)
                    if i % 50 == 0:
                        s.wait_converged(input=uid)
                    else:
                        while s.next_frame().input < uid:
                            pass
                    counts[k] = i
                except gridleap.ServerError as e:
                    errors.append(f"session {k} update {i}: {e}")
    except Exception as e:  # a dropped stream ends the session: an error of the run
        errors.append(f"session {k}: {type(e).__name__}: {e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=os.environ.get("GRIDLEAP_BIN", str(ROOT / "build/release/server/cli/gridleap")))
    ap.add_argument("--engine", default="vulkan")
    ap.add_argument("--sessions", type=int, default=8)
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument("--size", type=lambda s: tuple(int(x) for x in s.split("x")), default=(96, 72))
    ap.add_argument("--interval", type=float, default=1.0, help="seconds between samples")
    args = ap.parse_args()

    cmd = [args.bin, "serve", "--listen", "127.0.0.1:0", "--engine", args.engine,
           "--procedural", "procedural:mandelbulb?size=128", "--procedural", "procedural:marschner-lobb?size=64"]
    srv = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = srv.stdout.readline()
    if "listening on" not in line:
        srv.kill()
        sys.exit("server did not start: " + line + srv.stderr.read())
    url = line.split("listening on ")[1].split()[0]

    errors, counts = [], [0] * args.sessions
    samples, done = [], threading.Event()
    t0 = time.monotonic()

    def sample():
        while not done.is_set():
            f = proc_figures(srv.pid)
            f["t"] = round(time.monotonic() - t0, 2)
            f["updates"] = sum(counts)
            samples.append(f)
            done.wait(args.interval)

    sampler = threading.Thread(target=sample)
    sampler.start()
    threads = [threading.Thread(target=session, args=(url, k, args, errors, counts)) for k in range(args.sessions)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    done.set()
    sampler.join()
    samples.append({**proc_figures(srv.pid), "t": round(time.monotonic() - t0, 2), "updates": sum(counts)})
    metrics = gridleap.Client(url)._request("GET", "/metrics")[0].decode()
    srv.terminate()
    rc = srv.wait(30)

    n = len(samples)
    q1, q2, q3 = samples[n // 4: n // 2] or samples, samples[: n // 4] or samples, samples[3 * n // 4:] or samples
    warm_rss, end_rss = max(s["VmRSS"] for s in q1), max(s["VmRSS"] for s in q3)
    warm_fds, end_fds = max(s["fds"] for s in q2 + q1), max(s["fds"] for s in q3)
    warm_thr, end_thr = max(s["Threads"] for s in q2 + q1), max(s["Threads"] for s in q3)
    # Least-squares slope of RSS over updates after the warm-up quarter: a leak of anything kept
    # per frame (a picture, a message) shows as kilobytes per update.
    tail = [s for s in samples[n // 4:] if s["updates"] > 0] or samples
    mu, mr = sum(s["updates"] for s in tail) / len(tail), sum(s["VmRSS"] for s in tail) / len(tail)
    var = sum((s["updates"] - mu) ** 2 for s in tail)
    slope = sum((s["updates"] - mu) * (s["VmRSS"] - mr) for s in tail) / var if var else 0.0
    flat = {
        "rss": end_rss <= warm_rss * 1.05 + 8 * 2**20 and slope < 1024,
        "fds": end_fds <= warm_fds,
        "threads": end_thr <= warm_thr,
    }
    step = max(1, n // 40)
    out = {
        "bench": "soak", "engine": args.engine, "sessions": args.sessions, "updates_per_session": args.updates,
        "size": "%dx%d" % args.size, "seconds": round(samples[-1]["t"], 1),
        "updates_done": sum(counts), "errors": errors[:20], "error_count": len(errors),
        "server_exit": rc,
        "peak_rss_mib": round(max(s["VmHWM"] for s in samples) / 2**20, 1),
        "rss_mib": {"warm": round(warm_rss / 2**20, 1), "end": round(end_rss / 2**20, 1)},
        "rss_bytes_per_update": round(slope, 1),
        "fds": {"warm": warm_fds, "end": end_fds, "min": min(s["fds"] for s in samples)},
        "threads": {"warm": warm_thr, "end": end_thr},
        "frames_sent": next((float(l.split()[1]) for l in metrics.splitlines()
                             if l.startswith("gridleap_frames_sent_total")), None),
        "flat": flat,
        "ok": all(flat.values()) and not errors and rc == 0 and sum(counts) == args.sessions * args.updates,
        "samples": [{"t": s["t"], "updates": s["updates"], "rss_mib": round(s["VmRSS"] / 2**20, 1),
                     "fds": s["fds"], "threads": s["Threads"]} for s in samples[::step]],
    }
    print(json.dumps(out, indent=1))
    sys.exit(0 if out["ok"] else 1)


if __name__ == "__main__":
    main()
