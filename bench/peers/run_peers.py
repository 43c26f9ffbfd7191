#!/usr/bin/env python3
"""gridleap next to VTK on one scene, alternating runs in one session; prints JSON.

  bench/peers/run_peers.py --gridleap build/rel/server/cli/gridleap \
      --source data/stores/mni152_t1.glstore --size 1920x1080 --frames 12 --reps 3

Per renderer, each time from the start of rendering (gridleap: renderer creation included):
the first image (gridleap's preview), the first full-size image, the first image within 30 dB
of the frame's converged one (PSNR over the pixels the volume covers, from a second gridleap
run of frame 0 with `bench render --pass-psnr`, so that keeping the pass pictures costs the main
run nothing), the converged frame; the median of the same frames on both sides (the rotation's
frames after the first: warm), peak RSS, PSNR of frame 0 against gridleap's reference renderer
(level 0, converged). Every VTK frame is whole and converged, so its first image is all four.
The scene: the source's level 0 (dumped to raw by `gridleap bench render --dump-raw`),
gridleap's rotation cameras, the same TF, viewport and step.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import matplotlib
matplotlib.use("Agg")
import matplotlib.image as mpimg
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import scene  # noqa: E402


def run_json(cmd):
    """Runs cmd, returns (its JSON stdout, its peak RSS in MB from wait4, wall seconds)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = p.communicate()
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}: {err.strip()[-2000:]}")
    return json.loads(out), wall


def png_rgb8(path):
    a = mpimg.imread(path)
    if a.dtype != np.uint8:
        a = np.round(a * 255).astype(np.uint8)
    return a[..., :3]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gridleap", default=os.environ.get("GRIDLEAP_BIN", "build/rel/server/cli/gridleap"))
    ap.add_argument("--source", default="data/stores/mni152_t1.glstore")
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--engine", default="vulkan", help="gridleap engine: vulkan | reference")
    ap.add_argument("--pool-mb", type=int, default=64,
                    help="gridleap's brick pool, MiB (the MNI T1 needs ~5 MiB of bricks; the pool is committed at start)")
    ap.add_argument("--preview", type=int, default=8,
                    help="gridleap's first pass of each frame at 1/N size (its first image); 0: none")
    ap.add_argument("--mappers", default="fixed,gpu")
    ap.add_argument("--tf")
    ap.add_argument("--work", help="folder for the raw volume and images (default: a temp folder)")
    ap.add_argument("--out", help="write the JSON here too")
    ap.add_argument("--batch", type=int, default=0,
                    help="also run `gridleap batch` orbits of N and 1 frames (PNG, same size, step, TF and"
                         " rotation cameras) and report (t_N - t_1) / (N - 1) per frame")
    a = ap.parse_args()
    work = a.work or tempfile.mkdtemp(prefix="gridleap-peers-")
    os.makedirs(work, exist_ok=True)
    raw = os.path.join(work, "volume.raw")
    tf_args = ["--tf", a.tf] if a.tf else []
    log = lambda s: print("run_peers:", s, file=sys.stderr, flush=True)  # noqa: E731

    info, _ = run_json([a.gridleap, "bench", "render", "--source", a.source, "--dump-raw", raw])
    log(f"dumped {info['dims']} {info['dtype']} to {raw}")
    ref_png = os.path.join(work, "reference.png")
    log("gridleap reference renderer, frame 0, level 0")
    ref, ref_wall = run_json([a.gridleap, "bench", "render", "--source", a.source, "--size", a.size,
                              "--engine", "reference", "--full-res", "--frames", "1", "--scenario", "rotation",
                              "--step", str(a.step), "--first-image", ref_png] + tf_args)
    ref_img = png_rgb8(ref_png)

    runs = {"gridleap-" + a.engine: [], **{"vtk-" + m: [] for m in a.mappers.split(",") if m}}
    if a.batch > 1:
        runs["gridleap-batch"] = []

    def batch_wall(frames, rep):
        """Wall seconds of a `gridleap batch` orbit of `frames` frames (the rotation's cameras)."""
        job = {"dataset": os.path.abspath(a.source), "width": int(a.size.split("x")[0]),
               "height": int(a.size.split("x")[1]), "format": "png",
               "options": {"engine": a.engine, "step": a.step, "pool_mb": a.pool_mb},
               "tf": scene.load_tf(a.tf),
               "camera_path": {"orbit": {"frames": frames, "axis": [0, 0, 1], "elevation": 20, "distance": 2.2}}}
        jp = os.path.join(work, f"batch-{frames}-{rep}.json")
        with open(jp, "w") as f:
            json.dump(job, f)
        out_dir = os.path.join(work, f"batch-{frames}-{rep}")
        t0 = time.perf_counter()
        p = subprocess.run([a.gridleap, "batch", jp, "-o", out_dir, "--quiet"], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(f"gridleap batch exited {p.returncode}: {p.stderr.strip()[-2000:]}")
        return wall, os.path.join(out_dir, "frame_00000.png")
    for rep in range(a.reps):
        for name in runs:
            png = os.path.join(work, f"{name}-{rep}.png")
            try:
                if name == "gridleap-batch":
                    w1, _ = batch_wall(1, rep)
                    wn, png0 = batch_wall(a.batch, rep)
                    os.replace(png0, png)
                    wall = wn
                    r = {"renderer": name, "batch_frames": a.batch, "job_1_s": w1, "job_n_s": wn,
                         "median_frame_ms": 1000 * (wn - w1) / (a.batch - 1)}
                elif name.startswith("gridleap"):
                    common = [a.gridleap, "bench", "render", "--source", a.source, "--size", a.size,
                              "--engine", a.engine, "--scenario", "rotation", "--step", str(a.step),
                              "--preview", str(a.preview), "--pool-mb", str(a.pool_mb)] + tf_args
                    j, wall = run_json(common + ["--frames", str(a.frames), "--first-image", png])
                    s = j["scenarios"][0]["summary"]
                    init = j["renderer_init_ms"]
                    pj, _ = run_json(common + ["--frames", "1", "--pass-psnr", "--per-pass"])
                    ps = pj["scenarios"][0]["summary"]
                    f0 = pj["scenarios"][0]["frames"][0]
                    r = {"renderer": name, "first_image_ms": init + s["first_image_ms"],
                         "first_pass_ms": s["first_image_ms"], "renderer_init_ms": init,
                         "first_full_size_ms": init + s["first_full_size_ms"],
                         "first_within_30db_ms": pj["renderer_init_ms"] + ps["first_within_30db_ms"],
                         "converged_ms": init + s["first_converged_ms"], "median_frame_ms": s["median_frame_ms"],
                         "median_warm_frame_ms": s["median_warm_frame_ms"], "peak_rss_mb": j["peak_rss_mb"],
                         "all_converged": j["all_converged"], "machine": j["machine"],
                         "frame0_passes": [{"end_ms": p["end_ms"], "psnr_vs_converged_db": p["psnr_vs_converged_db"]}
                                           for p in f0["per_pass"]]}
                else:
                    j, wall = run_json([sys.executable, os.path.join(HERE, "vtk_render.py"), "--raw", raw,
                                        "--dims", *map(str, info["dims"]), "--dtype", info["dtype"],
                                        "--value-range", *map(str, info["value_range"]),
                                        "--mapper", name[4:], "--size", a.size, "--frames", str(a.frames),
                                        "--step", str(a.step), "--png", png] + tf_args)
                    r = j
                    # Every VTK frame is whole and converged: its first image is full size and final.
                    r["first_full_size_ms"] = r["first_within_30db_ms"] = r["first_image_ms"]
                r["psnr_vs_reference_db"] = scene.psnr_rgb8(png_rgb8(png), ref_img)
                r["process_wall_s"] = wall
                r["rep"] = rep
            except Exception as e:  # a mapper that cannot run here is reported, not fatal
                r = {"renderer": name, "rep": rep, "error": str(e)}
            log(json.dumps({k: v for k, v in r.items() if k not in ("frame_ms", "machine")}))
            runs[name].append(r)

    def med(rs, key):
        v = [r[key] for r in rs if key in r]
        return statistics.median(v) if v else None

    summary = {}
    for name, rs in runs.items():
        summary[name] = {k: med(rs, k) for k in ("first_image_ms", "first_full_size_ms", "first_within_30db_ms",
                                                  "median_frame_ms", "median_warm_frame_ms",
                                                  "converged_ms", "peak_rss_mb", "psnr_vs_reference_db")}
        errs = [r["error"] for r in rs if "error" in r]
        if errs:
            summary[name]["error"] = errs[0]
    g = summary["gridleap-" + a.engine]
    ratios = {}
    # VTK's time over gridleap's, each the same measure of the same frames (> 1: gridleap is faster).
    for name, s in summary.items():
        if name.startswith("vtk") and s.get("median_warm_frame_ms") and g.get("median_warm_frame_ms"):
            ratios[name] = {
                "warm_frame_speedup": s["median_warm_frame_ms"] / g["median_warm_frame_ms"],
                "first_image_speedup": s["first_image_ms"] / g["first_image_ms"],
                "first_full_size_speedup": s["first_full_size_ms"] / g["first_full_size_ms"],
                "first_within_30db_speedup": s["first_within_30db_ms"] / g["first_within_30db_ms"],
                "converged_frame_speedup": s["converged_ms"] / g["converged_ms"],
            }
    b = summary.get("gridleap-batch")
    if b and b.get("median_frame_ms"):
        for name, s in summary.items():
            # The batch figure is the mean of frames 2..N (a job's time less a 1-frame job's): VTK's warm frames.
            if name.startswith("vtk") and s.get("median_warm_frame_ms"):
                ratios.setdefault(name, {})["batch_frame_speedup"] = s["median_warm_frame_ms"] / b["median_frame_ms"]
    out = {"bench": "peers", "source": a.source, "volume": info, "size": a.size, "frames": a.frames,
           "step": a.step, "reps": a.reps, "engine": a.engine, "preview": a.preview, "pool_mb": a.pool_mb, "reference_wall_s": ref_wall,
           "summary": summary, "ratios_vtk_over_gridleap": ratios, "runs": runs, "work": work}
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
