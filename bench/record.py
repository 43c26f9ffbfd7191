#!/usr/bin/env python3
"""Runs the benches behind docs/benchmarks.md, keeps each one's JSON in a record, and writes the
table of current figures from that record.

  bench/record.py --gridleap build/release/server/cli/gridleap [--only NAMES] \\
      [--import-row NAME=PATH ...] [--out docs/bench/data/record.json] [--table docs/benchmarks.md]
  bench/record.py --table-only            # the table again from the record, nothing run

NAMES: comma-separated benches or groups (`bench/record.py --list`): `quick` (every bench but
the slow ones, minutes), `slow` (the VTK peers, Fig 9 and the TF change at 1024^3, the 8192^3
and 1024^3 scale lines), `serve` (the stream-session benches), `all`. Each bench runs its commands under `nice -n 10`, one after
another, and its entry in the record holds the commands, their JSON, the date, the machine,
the load average before and after, and the commit (with `dirty` when tracked files outside
docs/ differ from it). A bench not run keeps its entry: every row of the table names the run
it comes from. `--import-row NAME=PATH` takes a bench's JSON from a file that another process
wrote (the OME-Zarr 2048^3 line, 35 minutes of export) instead of running it; its commit is
the file's "commit" field, else `--import-commit`, else HEAD.

The table sits between the markers below in --table; everything else in that file is kept.
"""
import argparse
import datetime
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BEGIN = "<!-- record.py: table begin -->"
END = "<!-- record.py: table end -->"
MNI = "data/stores/mni152_t1.glstore"


# --- the benches -------------------------------------------------------------------------------
# Each bench: its group, its commands (argv lists; "{G}" is the gridleap binary, "{PY}" the
# Python with the client's packages (--python), "{PY3}" this Python (numpy, matplotlib and vtk
# from deploy/install-bench.sh), "{TMP}" a scratch folder, "{OUT}" a file whose JSON the
# command writes instead of stdout), and a function from its results to table rows.

def serve(*args):
    return ["{G}", "bench", "serve", "--data", "data/stores", "--dataset", "mni152_t1", *args]


MODE_BASE = ["{G}", "bench", "render", "--source", MNI, "--size", "1920x1080", "--engine", "vulkan",
             "--frames", "4", "--scenario", "rotation", "--step", "0.5", "--preview", "8", "--pool-mb", "64"]
SCALE = ["{G}", "bench", "render", "--size", "1920x1080", "--pool-mb", "512", "--cache-mb", "1024",
         "--frames", "1", "--scenario", "rotation", "--engine", "vulkan"]

BENCHES = {
    "import_synthetic": ("quick", [["{G}", "bench", "import", "--synthetic", "512", "--brick-sizes", "16,32,64,128,256"]]),
    "import_mni": ("quick", [["{G}", "bench", "import", "--input", "data/raw/mni152_t1.nii.gz"]]),
    "paper": ("quick", [["{G}", "bench", "paper", "--quick", "--engine", "vulkan", "--mni", MNI,
                         "--out", "docs/bench/data/paper"],
                        ["{PY3}", "bench/plot.py", "docs/bench/data/paper", "--png", "docs/bench/img"]]),
    # Figure 9 and the TF change on the Mandelbulb 1024^3 (the paper's smallest), where they take
    # passes enough to compare; minutes on lavapipe.
    "paper_640": ("slow", [["{G}", "bench", "paper", "--engine", "vulkan", "--size", "640x360", "--frames", "4",
                            "--only", "fig9,tf_change", "--mni", MNI, "--out", "docs/bench/data/paper-640x360"],
                           ["{PY3}", "bench/plot.py", "docs/bench/data/paper-640x360", "--png", "docs/bench/img/640x360"]]),
    "serve_interaction": ("serve", [serve("--scenario", "interaction", "--size", "1280x720", "--updates", "20")]),
    "serve_second_session": ("serve", [serve("--scenario", "second-session", "--size", "960x540")] * 3),
    # Five runs: the p90 of 20 updates moves by a frame or two from run to run; the row is the median.
    "serve_cold_neighbour": ("serve", [serve("--scenario", "cold-neighbour", "--size", "960x540", "--updates", "20")] * 5),
    "serve_memory": ("serve", [serve("--sessions", str(n), "--size", "960x540", "--updates", "5", "--engine", "vulkan")
                               for n in (1, 8)]),
    "serve_cold_first": ("serve", [["{PY}", "bench/serve_cold_first.py", "--gridleap", "{G}", "--data", "data/stores",
                                    "--dataset", "mni152_t1", "--size", "1920x1080", "--reps", "3"]]),
    "overlap": ("quick", [["{G}", "render", MNI, "-o", "{TMP}/cold.png", "--size", "1920x1080", "--stats", "{OUT}"]] * 3),
    "http_cold": ("quick", [["{PY3}", "bench/http_cold.py", "--gridleap", "{G}", "--store", MNI, "--size", "1920x1080",
                             "--delay-ms", "20", "--frames", "11", "--reps", "3"]]),
    "http_cold_zarr": ("quick", [["{PY3}", "bench/http_cold.py", "--gridleap", "{G}", "--store", MNI, "--size", "1920x1080",
                                  "--delay-ms", "20", "--frames", "11", "--reps", "3",
                                  "--as-zarr", "--zarr-version 3 --chunk 32 --shard 128"]]),
    # Five turns of DVR, iso and MIP: the ratios are the medians of each turn's (single runs of one
    # binary here range over ±30 %).
    "modes": ("quick", [MODE_BASE, MODE_BASE + ["--mode", "iso", "--iso", "80"], MODE_BASE + ["--mode", "mip"]] * 5 + [
                        ["{G}", "bench", "render", "--source", MNI, "--size", "512x512", "--engine", "vulkan",
                         "--frames", "6", "--scenario", "rotation", "--step", "0.5", "--preview", "0", "--pool-mb", "64",
                         "--modes-json", '{"slice": {"origin": [0, 0, 0.02], "right": [1, 0, 0], "up": [0, 1, 0], "width": 1.0}}']]),
    "soak": ("quick", [["{PY}", "bench/soak.py", "--bin", "{G}", "--sessions", "8", "--updates", "1000"]]),
    "peers": ("slow", [["{PY3}", "bench/peers/run_peers.py", "--gridleap", "{G}", "--source", MNI, "--size", "1920x1080",
                        "--frames", "11", "--reps", "2", "--mappers", "fixed,gpu", "--batch", "11"]]),
    # The frame as `gridleap render` makes it (only the converged frame is used: --final-only),
    # and as a viewer's stream does (every pass's image shown).
    "scale_8192": ("slow", [SCALE + ["--source", "procedural:mandelbulb?size=8192", "--final-only"]]),
    "scale_8192_progressive": ("slow", [SCALE + ["--source", "procedural:mandelbulb?size=8192"]]),
    "scale_1024": ("slow", [SCALE + ["--source", "procedural:mandelbulb?size=1024", "--final-only"]]),
    # 2048^3 exported to OME-Zarr v3 (about 35 minutes here): usually imported with --import-row.
    "zarr_scale": ("import", [["{PY3}", "bench/zarr_scale.py", "--gridleap", "{G}", "--size", "2048",
                               "--frame", "1920x1080", "--engine", "vulkan"]]),
}
GROUPS = {"quick": [n for n, (g, _) in BENCHES.items() if g in ("quick", "serve")],
          "serve": [n for n, (g, _) in BENCHES.items() if g == "serve"],
          "slow": [n for n, (g, _) in BENCHES.items() if g == "slow"]}
GROUPS["all"] = GROUPS["quick"] + GROUPS["slow"]


# --- figures -----------------------------------------------------------------------------------

def ms(v):
    return f"{v / 1000:.2f} s" if v >= 10000 else f"{v:.0f} ms"


def passes(n):
    return f"{n} pass" + ("" if n == 1 else "es")


def ratio(v):
    return f"{v:.2f}×"


def row(what, figure, target=None, met=None):
    return {"what": what, "figure": figure, "target": target, "met": met}


def rows_import_synthetic(res):
    r = sorted(res[0]["results"], key=lambda x: x["brick"])
    return [
        row("import, ghost overhead against brick size (paper Fig 6), a 512³ volume",
            ", ".join(f"{x['ghost_overhead_percent']:.1f} % ({x['brick']})" for x in r)),
        row("import, build cost against brick size (paper Fig 8), 128 MiB",
            ", ".join(f"{x['cpu_seconds']:.2f} CPU s ({x['brick']})" for x in r) + "; wall "
            + " / ".join(f"{x['mb_per_s']:.0f}" for x in r) + " MB/s"),
        row("import, peak RSS (streaming), 128 MiB volume",
            ", ".join(f"{x['peak_rss_mb']:.1f} MiB ({x['brick']})" for x in r)),
    ]


def rows_import_mni(res):
    x = next(x for x in res[0]["results"] if x["brick"] == 64)
    return [row("MNI T1 NIfTI import at brick 64",
                f"{x['seconds']:.2f} s wall, {x['cpu_seconds']:.2f} CPU s, peak RSS {x['peak_rss_mb']:.1f} MiB, "
                f"store {x['output_bytes'] / 1e6:.2f} MB")]


def rows_paper(res):
    st = {s["study"]: s for s in res[0] if isinstance(s, dict) and "study" in s}
    out = []

    def at(study):
        c = study.get("config", {})
        return f"({'`--quick`, ' if c.get('quick') else ''}{c.get('size', '?')}, {c.get('frames', '?')}-frame rotations)"

    def ds(study):
        return short_source(study.get("dataset", "?"))
    if "table1" in st:
        t = [r for r in st["table1"]["rows"] if "summary" in r]
        out.append(row(f"paper Table 1 {at(st['table1'])}: median frame per dataset and render brick",
                       "; ".join(f"{short_source(r['dataset'])} b{r['brick']} {ms(r['summary']['median_frame_ms'])}" for r in t)))
    if "fig4" in st:
        out.append(row(f"paper Fig 4 {at(st['fig4'])}: host cache misses over a rotation, native (32 on disk) vs "
                       "rebricked (256 → 32)",
                       "; ".join(f"{short_source(r['dataset'])} {r['mode']} {r['cache']['misses']}" for r in st["fig4"]["rows"])))
    if "fig5" in st:
        rot = [r for r in st["fig5"]["by_brick"] if r.get("scenario") == "rotation" and "error" not in r]
        out.append(row(f"paper Fig 5 {at(st['fig5'])}: working set (max over a rotation) against render brick",
                       "; ".join(f"{short_source(r['dataset'])} b{r['brick']} {r['working_set_bytes_max'] / 2**20:.1f} MiB"
                                 f" (data {r['data_bytes'] / 2**20:.0f} MiB)" for r in rot)))
    if "fig9" in st:
        def reach(r, db):
            for i, v in enumerate(r["psnr_vs_converged"]):
                if v == "inf" or v >= db:
                    return f", {db} dB after pass {i + 1} ({ms(r['pass_end_ms'][i])})" if "pass_end_ms" in r else ""
            return ""
        out.append(row(f"paper Fig 9 {at(st['fig9'])}, {ds(st['fig9'])}: greedy vs global, 128-entry hash table, one cold "
                       "frame: passes and time to converge, first pass at 40 dB of the converged picture",
                       "; ".join(f"{r['strategy']} {r['passes']} passes, {ms(r['wall_ms'])}{reach(r, 40)}"
                                 for r in st["fig9"]["rows"])))
    if "tf_change" in st:
        t = st["tf_change"]
        if "warm_unchanged" in t:
            out.append(row(f"paper TF change {at(t)}, {ds(t)}: converged frame after a TF change vs the warm unchanged "
                           "frame of the same camera (the paper: ~6× on the RMI) and vs a cold start with the new TF",
                           f"unchanged {ms(t['warm_unchanged']['wall_ms'])} ({passes(t['warm_unchanged']['passes'])}), "
                           f"after the change {ms(t['after_change']['wall_ms'])} ({passes(t['after_change']['passes'])}): "
                           f"**{ratio(t['change_over_unchanged'])}**; cold start "
                           f"{ms(t['cold_start']['wall_ms'] + t['cold_init_ms'])} ({passes(t['cold_start']['passes'])}), "
                           f"{ratio(t['cold_over_change'])} the change's time"))
    if "hash_size" in st:
        out.append(row(f"paper hash-table size {at(st['hash_size'])}, {ds(st['hash_size'])}: passes of a cold frame "
                       "(entries)", ", ".join(f"{r['passes']} ({r['hash_size']})" for r in st["hash_size"]["rows"])))
    return out


def short_source(spec):
    return os.path.basename(spec).replace("procedural:", "").replace("?size=", " ").replace(".glstore", "")


def rows_peers(res):
    j = res[0]
    s, q = j["summary"], j["ratios_vtk_over_gridleap"]
    g, f, gpu = s.get("gridleap-vulkan", {}), s.get("vtk-fixed", {}), s.get("vtk-gpu", {})
    qf = q.get("vtk-fixed", {})
    out = []
    if qf:
        w = qf["warm_frame_speedup"]
        out.append(row(f"peers, MNI T1 1080p step 0.5 rotation: warm frame (median of frames 2–{j['frames']} on both sides)",
                       f"gridleap {ms(g['median_warm_frame_ms'])}, VTK 9 fixed-point {ms(f['median_warm_frame_ms'])}: "
                       f"**{ratio(w)} faster**" + (f"; VTK GPU mapper (llvmpipe) {ms(gpu['median_warm_frame_ms'])}"
                                                   if gpu.get("median_warm_frame_ms") else "")
                       + f"; PSNR vs the reference renderer {g['psnr_vs_reference_db']:.1f} dB",
                       "≥ 2× VTK fixed-point", w >= 2))
        fi = qf["first_image_speedup"]
        out.append(row("peers, same run: time to the first image (gridleap: renderer creation and the 1/8 preview; VTK: its first "
                       "Render(), set-up included)",
                       f"gridleap {ms(g['first_image_ms'])}, VTK fixed-point {ms(f['first_image_ms'])}: **{ratio(fi)} sooner**",
                       "≥ 10× sooner", fi >= 10))
        out.append(row("peers, same run: first full-size image / first within 30 dB of the converged frame "
                       "(covered pixels) / converged; every VTK frame is all three",
                       f"gridleap {ms(g['first_full_size_ms'])} / {ms(g['first_within_30db_ms'])} / {ms(g['converged_ms'])}"
                       f" vs VTK fixed-point {ms(f['first_image_ms'])}: {ratio(qf['first_full_size_speedup'])} / "
                       f"{ratio(qf['first_within_30db_speedup'])} / {ratio(qf['converged_frame_speedup'])} sooner"))
    b = s.get("gridleap-batch", {})
    if b.get("median_frame_ms") and f.get("median_warm_frame_ms"):
        x = b["median_frame_ms"] / f["median_warm_frame_ms"]
        out.append(row("batch vs VTK, same run: 11-frame 1080p orbit of the MNI T1, PNG; (11-frame job − 1-frame job) / 10",
                       f"`gridleap batch` {ms(b['median_frame_ms'])} a frame vs VTK fixed-point's warm median "
                       f"{ms(f['median_warm_frame_ms'])}: **{x:.2f}× VTK's time**", "≤ 0.5×", x <= 0.5))
    return out


def rows_scale(edge):
    def rows(res, runs):
        j = res[0]
        f = j["scenarios"][0]["frames"][0]
        cpu = f" ({runs[0]['cpu_s']:.0f} CPU s in all)" if runs and "cpu_s" in runs[0] else ""
        sm = j["scenarios"][0]["summary"]
        fig = (f"{'converged' if f['converged'] else 'NOT converged'} in {f['passes']} passes, "
               f"{f['wall_ms'] / 1000:.1f} s{cpu}; {sm['bricks_loaded']} bricks loaded (at most "
               f"{sm['working_set_bricks_max']} used by a pass), {sm['requests_dropped'] / 1e6:.0f} M requests dropped; "
               f"**peak RSS {j['peak_rss_mb']:.0f} MiB**")
        how = "final-only, as `gridleap render`" if j["config"]["final_only"] else "progressive, as a viewer's stream"
        what = f"Mandelbulb {edge}³ ({j['source']['virtual_bytes'] / 2**30:.0f} GiB virtual), cold 1080p frame ({how})"
        if edge == 8192 and j["config"]["final_only"]:
            ok = f["converged"] and f["wall_ms"] <= 49500 and j["peak_rss_mb"] < 3072
            return [row(what, fig, "≤ 49.5 s (half of 99 s), RSS < 3 GiB", ok)]
        return [row(what, fig)]
    return rows


def rows_serve_interaction(res):
    j = res[0]
    p = j["update_to_first_frame_ms"]
    return [row("interaction: one stream session, 1280×720, MNI T1, moving camera updates 150 ms apart, "
                "update → first frame that shows it",
                f"**median {ms(p['p50'])}**, p90 {ms(p['p90'])}, max {ms(p['max'])}, "
                f"{j['updates'] - j['updates_never_shown']} of {j['updates']} shown", "median ≤ 150 ms", p["p50"] <= 150)]


def rows_serve_second(res):
    sp = [r["speedup"] for r in res]
    br = [r["bricks_ratio"] for r in res]
    m = statistics.median(sp)
    return [row(f"a second session opens what a first rendered, 960×540 ({len(res)} runs)",
                "first session " + " / ".join(ms(r["first_session"]["open_to_converged_ms"]) for r in res)
                + ", second " + " / ".join(ms(r["second_session"]["open_to_converged_ms"]) for r in res)
                + f": **median {ratio(m)} sooner**, loading {100 * max(br):.1f} % of the bricks at most",
                "≥ 3× sooner, ≤ 10 % of the bricks", m >= 3 and max(br) <= 0.10)]


def rows_serve_neighbour(res):
    ordered = sorted(res, key=lambda r: r["p90_ratio"])
    j = ordered[len(ordered) // 2]
    return [row(f"warm frames of one session while another pages a cold dataset ({j['cold_dataset']}), 960×540, "
                f"median of {len(res)} runs",
                f"p90 update → converged {ms(j['warm_alone_ms']['p90'])} alone, "
                f"{ms(j['warm_beside_cold_ms']['p90'])} beside the cold session: **{ratio(j['p90_ratio'])}** "
                f"(runs: {', '.join(ratio(r['p90_ratio']) for r in res)})",
                "≤ 1.5×", j["p90_ratio"] <= 1.5)]


def rows_serve_memory(res, runs):
    a, b = (r["peak_rss_mb"] for r in runs)
    return [row("server memory, 1 vs 8 stream sessions on the MNI T1, 960×540 (peak RSS of each process, wait4)",
                f"{a:.0f} MB (1 session) vs {b:.0f} MB (8 sessions): **{ratio(b / a)}**", "≤ 1.5×", b / a <= 1.5)]


def rows_serve_cold_first(res):
    j = res[0]["by_preview"]
    p, n = j["8"], j["0"]
    return [row("cold stream session's first frame, MNI T1 1080p, a fresh `gridleap serve` per run (median of 3)",
                f"with the server's preview {ms(p['first_ms_median'])} vs {ms(n['first_ms_median'])} without "
                f"({ratio(n['first_ms_median'] / p['first_ms_median'])} sooner); converged {ms(p['converged_ms_median'])} "
                f"vs {ms(n['converged_ms_median'])}")]


def rows_overlap(res):
    parts, cpu, ok = [], [], True
    cores = os.cpu_count() or 1
    for r in res:
        t = r["total"]
        load = t["load_ms"] + t["upload_ms"]
        ok = ok and t["total_ms"] <= max(t["raycast_ms"], load)
        parts.append(f"{t['total_ms']:.0f} vs {t['raycast_ms']:.0f} + {load:.0f}")
        # On a CPU driver raycasting and loading share the cores: no schedule beats CPU / cores.
        cpu.append(f"{t['cpu_ms']:.0f} ms ({t['cpu_ms'] / t['total_ms']:.2f} of {cores} cores busy, "
                   f"bound {t['cpu_ms'] / cores:.0f} ms)")
    return [row(f"overlap: cold 1080p MNI render, passes' wall vs raycast + loading (pager threads) and upload ({len(res)} runs)",
                " / ".join(parts) + " ms; page waits " + " / ".join(f"{r['total']['page_wait_ms']:.0f}" for r in res) +
                " ms; process CPU over the passes " + " / ".join(cpu),
                "wall ≤ the larger of raycast and loading", ok)]


def reps_note(j):
    n = len(j.get("reps", []))
    return f", median of {n} turns" if n > 1 else ""


def reps_runs(j):
    r = j.get("reps", [])
    if len(r) < 2:
        return ""
    return (" (turns: cold " + ", ".join(ratio(x["cold_ratio"]) for x in r) +
            "; warm " + ", ".join(ratio(x["warm_ratio"]) for x in r) + ")")


def rows_http_cold(res):
    j = res[0]
    by = j["http"]["transport"]["bytes"] / j["store_bytes"]
    # Warm frames "equal": no slower than the local file's (within 10 %). Over HTTP they are often
    # faster, since coalesced range reads brought neighbouring bricks in with the cold frame. The
    # frame needs every chunk of this small store, so the store's size is the chunks it needed.
    ok = j["cold_ratio"] <= 2 and by <= 1.2 and j["warm_ratio"] <= 1.1
    return [row("cold render of the MNI T1 at 1080p over HTTP (20 ms added per request) vs the local file" + reps_note(j),
                f"first converged frame {ms(j['http']['first_converged_ms'])} vs {ms(j['local']['first_converged_ms'])}: "
                f"**{ratio(j['cold_ratio'])}**; warm frames {ratio(j['warm_ratio'])}{reps_runs(j)}; bytes fetched {by:.2f}× the store "
                f"({j['http']['transport']['requests']} requests)",
                "cold ≤ 2×, warm no slower (≤ 1.1×), bytes ≤ 1.2× the chunks needed (all of them here)", ok)]


def rows_http_cold_zarr(res):
    j = res[0]
    ok = j["cold_ratio"] <= 2 and j["warm_ratio"] <= 1.1
    return [row("the same, the MNI T1 exported to OME-Zarr v3 (chunk 32, shard 128) and read over HTTP vs the local folder" + reps_note(j),
                f"first converged frame {ms(j['http']['first_converged_ms'])} vs {ms(j['local']['first_converged_ms'])}: "
                f"**{ratio(j['cold_ratio'])}**; warm frames {ratio(j['warm_ratio'])}{reps_runs(j)}; "
                f"{j['http']['transport']['bytes'] / j['store_bytes']:.2f}× the image's bytes ({j['http']['transport']['requests']} requests)",
                "cold ≤ 2×, warm no slower (≤ 1.1×)", ok)]


def rows_modes(res):
    summ = [r["scenarios"][0]["summary"] for r in res]
    sl = summ[-1]
    turns = [summ[i:i + 3] for i in range(0, len(summ) - 1, 3)]  # (dvr, iso, mip) each
    warm = lambda x: x["median_warm_frame_ms"]
    d = statistics.median(warm(t[0]) for t in turns)
    iso_r = [warm(t[1]) / warm(t[0]) for t in turns]
    mip_r = [warm(t[2]) / warm(t[0]) for t in turns]
    n = f" ({len(turns)} turns, the median of each turn's ratio; turns: " if len(turns) > 1 else " ("
    runs = lambda rs: n + ", ".join(ratio(r) for r in rs) + ")"
    dvr, iso, mip = turns[0]
    return [
        row("modes: warm 1080p DVR frame, MNI rotation (the baseline of the modes)", f"{ms(d)}, {dvr['samples'] / 1e6:.1f} M samples"),
        row("modes: warm 1080p isosurface frame (iso 80), same", f"{ms(statistics.median(warm(t[1]) for t in turns))} = "
            f"**{ratio(statistics.median(iso_r))} DVR**" + runs(iso_r), "≤ 1.5× DVR", statistics.median(iso_r) <= 1.5),
        row("modes: warm 1080p MIP frame, same", f"{ms(statistics.median(warm(t[2]) for t in turns))} = "
            f"**{ratio(statistics.median(mip_r))} DVR**" + runs(mip_r) + f", {mip['samples'] / 1e6:.0f} M samples",
            "≤ 1.5× DVR", statistics.median(mip_r) <= 1.5),
        row("modes: warm 512² axial slice of the MNI T1", f"**{ms(sl['median_warm_frame_ms'])}**", "< 50 ms",
            sl["median_warm_frame_ms"] < 50),
    ]


def rows_soak(res):
    j = res[0]
    flat = all(j["flat"].values())
    return [row(f"soak: {j['sessions']} stream sessions × {j['updates_per_session']} updates, Vulkan, {j['size']}",
                f"{j['updates_done']} updates in {j['seconds']:.0f} s, {j['error_count']} errors; RSS "
                f"{j['rss_mib']['warm']:.1f} → {j['rss_mib']['end']:.1f} MiB after warm-up ({j['rss_bytes_per_update']:.0f} B "
                f"per update), descriptors {j['fds']['warm']} → {j['fds']['end']}, threads {j['threads']['warm']} → "
                f"{j['threads']['end']}", "flat, no error", flat and j["error_count"] == 0)]


def rows_zarr(res):
    j = res[0]
    return [row(f"OME-Zarr read in place over HTTP: {j['source']}, cold {j['frame']} frame",
                f"{'converged' if j['all_converged'] else 'NOT converged'} in {j['passes']:.0f} passes, "
                f"{j['first_converged_ms'] / 1000:.1f} s; {j['transport']['requests']} requests, "
                f"{j['transport']['bytes'] / 1e6:.1f} MB; **peak RSS {j['peak_rss_mb']:.0f} MiB**; "
                + (f"export {j['export']['seconds']:.0f} s" if "seconds" in j["export"] else "export reused from an earlier run"),
                "converged, RSS < 2 GiB", j["all_converged"] and j["peak_rss_mb"] < 2048)]


ROWS = {"import_synthetic": rows_import_synthetic, "import_mni": rows_import_mni, "paper": rows_paper,
        "paper_640": rows_paper,
        "serve_interaction": rows_serve_interaction, "serve_second_session": rows_serve_second,
        "serve_cold_neighbour": rows_serve_neighbour, "serve_memory": rows_serve_memory,
        "serve_cold_first": rows_serve_cold_first, "overlap": rows_overlap, "http_cold": rows_http_cold, "http_cold_zarr": rows_http_cold_zarr,
        "modes": rows_modes, "soak": rows_soak, "peers": rows_peers, "scale_8192": rows_scale(8192),
        "scale_8192_progressive": rows_scale(8192), "scale_1024": rows_scale(1024), "zarr_scale": rows_zarr}
ROWS_WANT_RUNS = {"serve_memory", "scale_8192", "scale_8192_progressive", "scale_1024"}  # rows from the processes' figures (peak RSS), not only their JSON


def bench_rows(name, entry):
    fn = ROWS[name]
    if name in ROWS_WANT_RUNS:
        return fn(entry["results"], entry["runs"])
    return fn(entry["results"])


# --- the table ---------------------------------------------------------------------------------

def run_label(e):
    m = e.get("machine", {})
    load = e.get("load_avg")
    commit = e.get("commit", "?") + ("+dirty" if e.get("dirty") else "")
    s = f"{e.get('date', '?')}, {m.get('cpu', '?')} ×{m.get('cores', '?')}, {commit}"
    if load:
        s += f", load {max(load[0][0], load[1][0]):.1f}"
    if e.get("imported"):
        s += ", imported"
    return s


def cell(s):
    return str(s).replace("|", "\\|").replace("\n", " ")


def command_text(e):
    return "; ".join(f"`{c}`" for c in dict.fromkeys(e["commands"]))


def table(record):
    lines = ["| what | figure | target | met | command | run (date, machine, commit, load) |",
             "|---|---|---|---|---|---|"]
    for name in BENCHES:
        e = record.get("benches", {}).get(name)
        if not e:
            continue
        try:
            rows = bench_rows(name, e)
        except (KeyError, TypeError, ValueError, IndexError, StopIteration, ZeroDivisionError) as ex:
            rows = [row(name, f"the record's JSON lacks a figure ({type(ex).__name__}: {ex})")]
        for r in rows:
            met = "" if r["met"] is None else ("met" if r["met"] else "**not met**")
            lines.append("| " + " | ".join(cell(x) for x in (r["what"], r["figure"], r["target"] or "", met,
                                                               command_text(e), run_label(e))) + " |")
    return "\n".join(lines) + "\n"


def write_table(record, path):
    try:
        with open(path) as f:
            text = f.read()
    except OSError as e:
        sys.exit(f"record.py: --table: {path}: {e.strerror}")
    if BEGIN not in text or END not in text:
        sys.exit(f"record.py: {path}: no '{BEGIN}' ... '{END}' markers to put the table between")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    atomic_write(path, head + BEGIN + "\n" + table(record) + END + tail)


def atomic_write(path, text):
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".record-")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(tmp, os.stat(path).st_mode & 0o777 if os.path.exists(path) else 0o644)  # mkstemp makes 0600
    os.replace(tmp, path)


# --- running -----------------------------------------------------------------------------------

def git(*args):
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout


def commit_state():
    """HEAD, and the tracked files outside docs/ that differ from it (the run is then +dirty)."""
    head = git("rev-parse", "--short", "HEAD").strip()
    # Porcelain lines are "XY PATH": the status columns may be blank, so the output is not stripped.
    changed = [l[3:] for l in git("status", "--porcelain", "--untracked-files=no").splitlines() if l.strip()]
    return head, [p for p in changed if not p.startswith("docs/")]


def machine():
    m = {"cores": os.cpu_count(), "kernel": platform.release()}
    with open("/proc/cpuinfo") as f:
        m["cpu"] = next((l.split(":", 1)[1].strip() for l in f if l.startswith("model name")), "?")
    with open("/proc/meminfo") as f:
        kb = next(int(l.split()[1]) for l in f if l.startswith("MemTotal:"))
    m["mem_gib"] = round(kb / 2**20)
    return m


def parse_json_output(text):
    """One JSON document, or JSON lines (bench paper prints one line per study)."""
    text = text.strip()
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return [json.loads(l) for l in text.splitlines() if l.strip().startswith("{")]


def run_command(argv, log):
    """Runs argv under nice; returns its JSON, peak RSS (MB, wait4) and wall seconds."""
    with tempfile.TemporaryDirectory(prefix="record-") as tmp:
        out = os.path.join(tmp, "out.json")
        argv = [a.replace("{TMP}", tmp).replace("{OUT}", out) for a in argv]
        log("$ " + shlex.join(argv))
        t0 = time.perf_counter()
        p = subprocess.Popen(["nice", "-n", "10", *argv], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        stdout, stderr = p.communicate()
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(f"{shlex.join(argv)} exited {p.returncode}: {stderr.strip()[-1500:]}")
        if os.path.exists(out):
            with open(out) as f:
                result = json.load(f)
        else:
            result = parse_json_output(stdout)
    return result, wall


def shown_command(argv, args=None):
    """The command as the table shows it: `gridleap` for the binary, paths relative to the repository."""
    def rel(p):
        return os.path.relpath(p, ROOT) if p and os.path.isabs(p) and p.startswith(ROOT) else p
    sub = {"{G}": rel(args.gridleap) if args else "build/release/server/cli/gridleap",
           "{PY}": rel(args.python) if args else "build/venv-python/bin/python", "{PY3}": "python3"}
    out = ["gridleap" if i == 0 and a == "{G}" else sub.get(a, a) for i, a in enumerate(argv)]
    return shlex.join(a.replace("{TMP}/", "").replace("{OUT}", "stats.json") for a in out)


def run_bench(name, args, log):
    group, commands = BENCHES[name]
    subst = {"{G}": args.gridleap, "{PY}": args.python, "{PY3}": sys.executable}
    entry = {"commands": [], "results": [], "runs": []}
    head, changed = commit_state()
    entry.update(commit=head, dirty=bool(changed), changed=changed, machine=machine(),
                 date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%MZ"))
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    for argv in commands:
        entry["commands"].append(shown_command(argv, args))
        argv = [subst.get(a, a) for a in argv]
        result, wall, rss, cpu = run_measured(argv, log)
        if isinstance(result, list) and result and all(isinstance(r, dict) and "file" in r for r in result):
            result = [load_json(os.path.join(ROOT, r["file"])) for r in result]  # bench paper: a file per study
        entry["results"].append(result)
        entry["runs"].append({"wall_s": round(wall, 3), "cpu_s": cpu, "peak_rss_mb": rss})
    entry["seconds"] = round(time.perf_counter() - t0, 1)
    entry["load_avg"] = [list(load0), list(os.getloadavg())]
    return entry


def run_measured(argv, log):
    """run_command with the child's own peak RSS, from a wait4 on a fork that runs it."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child runs the command and reports its JSON and wall time through the pipe
        os.close(r)
        try:
            res, wall = run_command(argv, log)
            payload = json.dumps({"result": res, "wall": wall})
            code = 0
        except Exception as e:  # noqa: BLE001 (the parent reports it)
            payload, code = json.dumps({"error": str(e)}), 1
        with os.fdopen(w, "w") as f:
            f.write(payload)
        os._exit(code)
    os.close(w)
    with os.fdopen(r) as f:
        data = f.read()
    _, status, ru = os.wait4(pid, 0)
    msg = json.loads(data) if data else {"error": f"the runner's child died (status {status})"}
    if "error" in msg:
        raise RuntimeError(msg["error"])
    # The fork's rusage covers its waited-for children, the command and its helpers: their peak
    # RSS, and their CPU time (on a shared box less sensitive to the load than the wall time).
    return msg["result"], msg["wall"], round(ru.ru_maxrss / 1024, 1), round(ru.ru_utime + ru.ru_stime, 2)


def expand(only):
    names = []
    for n in only.split(","):
        n = n.strip()
        if not n:
            continue
        if n in GROUPS:
            names += GROUPS[n]
        elif n in BENCHES:
            names.append(n)
        else:
            sys.exit(f"record.py: --only: '{n}' is neither a bench nor a group (--list shows them)")
    return list(dict.fromkeys(names))


def load_json(path):
    with open(path) as f:
        return json.load(f)


def load_record(path):
    if not os.path.exists(path):
        return {"benches": {}}
    with open(path) as f:
        try:
            rec = json.load(f)
        except json.JSONDecodeError as e:
            sys.exit(f"record.py: {path}: not valid JSON ({e})")
    if not isinstance(rec.get("benches"), dict):
        sys.exit(f"record.py: {path}: no 'benches' object")
    return rec


def import_row(spec, commits, log):
    name, sep, path = spec.partition("=")
    if not sep or name not in BENCHES:
        sys.exit(f"record.py: --import-row: '{spec}' is not NAME=PATH with NAME a bench")
    try:
        with open(path) as f:
            res = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"record.py: --import-row {name}: {path}: {e}")
    if not isinstance(res, dict):
        sys.exit(f"record.py: --import-row {name}: {path}: not a JSON object")
    head, _ = commit_state()
    m = machine()
    mtime = datetime.datetime.fromtimestamp(os.path.getmtime(path), datetime.timezone.utc)
    _, commands = BENCHES[name]
    log(f"imported {name} from {path}")
    return {"commands": [shown_command(c) for c in commands],
            "results": [res], "runs": [], "imported": path,
            "commit": res.get("commit") or commits.get(name) or head, "dirty": False,
            "machine": res.get("machine") if isinstance(res.get("machine"), dict) else m,
            "date": res.get("date") or mtime.strftime("%Y-%m-%d %H:%MZ")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gridleap", default="build/release/server/cli/gridleap")
    ap.add_argument("--python", default=None,
                    help="Python with the client's packages for the helper scripts (default: build/venv-python/bin/python "
                         "if present, else this one)")
    ap.add_argument("--only", default="quick", help="comma-separated benches or groups (default: quick)")
    ap.add_argument("--import-row", action="append", default=[], metavar="NAME=PATH")
    ap.add_argument("--import-commit", action="append", default=[], metavar="NAME=COMMIT")
    ap.add_argument("--out", default="docs/bench/data/record.json")
    ap.add_argument("--table", default="docs/benchmarks.md")
    ap.add_argument("--table-only", action="store_true", help="write the table from the record, run nothing")
    ap.add_argument("--list", action="store_true")
    a = ap.parse_args()
    log = lambda s: print("record:", s, file=sys.stderr, flush=True)  # noqa: E731
    if a.list:
        for n, (g, cmds) in BENCHES.items():
            print(f"{n:22s} {g:7s} {len(cmds)} command(s)")
        print("groups:", ", ".join(f"{g} = {','.join(v)}" for g, v in GROUPS.items()))
        return 0
    os.chdir(ROOT)
    rec = load_record(a.out)
    if not a.table_only:
        names = expand(a.only) if a.only else []  # a bad name is the first thing to say
        a.gridleap = os.path.abspath(a.gridleap)
        if not os.access(a.gridleap, os.X_OK):
            sys.exit(f"record.py: --gridleap: {a.gridleap} is not an executable")
        # The benches run at nice 10 and the server's loaders 19 steps below its render thread:
        # started niced already, the loaders hit the limit (19) and lose that offset, and the
        # serve rows measure another server.
        if names and os.nice(0) > 0:
            sys.exit(f"record.py: running at nice {os.nice(0)}: start it at nice 0 (it nices the benches itself)")
        venv = os.path.join(ROOT, "build/venv-python/bin/python")
        a.python = a.python or (venv if os.path.exists(venv) else sys.executable)
        commits = dict(s.partition("=")[::2] for s in a.import_commit)
        for spec in a.import_row:
            name = spec.partition("=")[0]
            rec["benches"][name] = import_row(spec, commits, log)
        imported = {s.partition("=")[0] for s in a.import_row}
        failed = []
        for name in names:
            if name in imported:
                continue
            try:
                rec["benches"][name] = run_bench(name, a, log)
                log(f"{name}: {rec['benches'][name]['seconds']} s")
            except RuntimeError as e:
                failed.append(name)
                log(f"{name} FAILED (its earlier entry is kept): {e}")
            atomic_write(a.out, json.dumps(rec, indent=1) + "\n")  # each bench kept as soon as it ran
        atomic_write(a.out, json.dumps(rec, indent=1) + "\n")
    write_table(rec, a.table)
    if not a.table_only and failed:
        log("failed: " + ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
