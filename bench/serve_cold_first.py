#!/usr/bin/env python3
"""Time a cold stream session's first frame and converged frame, with and without the server's
preview pass (options.preview): a fresh `gridleap serve` per run, so the host cache and the
session's renderer both start empty. Prints JSON (medians over --reps runs, each preview setting
alternating within a run so both see the same machine load).

  build/venv-python/bin/python bench/serve_cold_first.py --gridleap build/release/server/cli/gridleap \
      --data data/stores --dataset mni152_t1 --size 1920x1080 --reps 3
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "client", "python"))
import gridleap  # noqa: E402


def run_once(args, preview):
    srv = subprocess.Popen([args.gridleap, "serve", "--data", args.data, "--listen", f"127.0.0.1:{args.port}",
                            "--procedural", "none"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        c = gridleap.Client(f"http://127.0.0.1:{args.port}")
        for _ in range(200):
            try:
                c.datasets()
                break
            except Exception:
                time.sleep(0.05)
        w, h = (int(v) for v in args.size.split("x"))
        t0 = time.monotonic()
        s = c.stream(args.dataset, size=(w, h), preview=preview)
        first, frames = None, 0
        for f in s:
            frames += 1
            if first is None:
                first = time.monotonic() - t0
            if f.converged:
                break
        conv = time.monotonic() - t0
        s.close()
        return {"first_ms": first * 1000, "converged_ms": conv * 1000, "frames": frames}
    finally:
        srv.terminate()
        srv.wait()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gridleap", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--previews", default="8,0")
    ap.add_argument("--port", type=int, default=18931)
    args = ap.parse_args()
    previews = [int(p) for p in args.previews.split(",")]
    runs = {p: [] for p in previews}
    for _ in range(args.reps):
        for p in previews:
            runs[p].append(run_once(args, p))
            if sys.stderr.isatty():
                print(f"preview {p}: {runs[p][-1]}", file=sys.stderr)
    out = {"dataset": args.dataset, "size": args.size, "reps": args.reps, "by_preview": {}}
    for p, rs in runs.items():
        out["by_preview"][str(p)] = {
            "first_ms_median": round(statistics.median(r["first_ms"] for r in rs), 1),
            "converged_ms_median": round(statistics.median(r["converged_ms"] for r in rs), 1),
            "runs": rs,
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
