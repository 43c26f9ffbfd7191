#!/usr/bin/env python3
"""Turns the JSON of `gridleap bench paper --out DIR` into PNG figures in DIR (or --png DIR).

  python3 bench/plot.py DIR [--png OUTDIR]
"""
import argparse
import json
import os
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import LogLocator, MaxNLocator, NullFormatter, ScalarFormatter  # noqa: E402

MB = 1 << 20


def plain_log(ax, axis="y"):
    """Log scale with plain major labels and no minor labels (the 2×10^4 3×10^4 ... that overlap)."""
    a = ax.yaxis if axis == "y" else ax.xaxis
    a.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    f = ScalarFormatter()
    f.set_scientific(False)
    a.set_major_formatter(f)
    a.set_minor_formatter(NullFormatter())


def load(d, name):
    p = os.path.join(d, name + ".json")
    if not os.path.exists(p):
        return None
    with open(p) as f:
        j = json.load(f)
    if "error" in j:
        print(f"plot: {name}: skipped, the study failed: {j['error']}", file=sys.stderr)
        return None
    return j


def short(ds):
    return ds.replace("procedural:", "").replace("?size=", " ").split("/")[-1]


def table1(j, out):
    rows = j["rows"]
    dss = list(dict.fromkeys(r["dataset"] for r in rows))
    bricks = sorted({r["brick"] for r in rows})
    fig, ax = plt.subplots(figsize=(8, 4))
    w = 0.8 / len(bricks)
    for bi, b in enumerate(bricks):
        ys = [next((r["summary"]["median_frame_ms"] for r in rows if r["dataset"] == d and r["brick"] == b and "summary" in r), 0)
              for d in dss]
        ax.bar([i + bi * w for i in range(len(dss))], ys, w, label=f"{b}³")
    ax.set_xticks([i + w * (len(bricks) - 1) / 2 for i in range(len(dss))], [short(d) for d in dss])
    ax.set_ylabel("median ms per frame (rotation)")
    pos = [y for b in bricks for r in rows if r["brick"] == b and "summary" in r
           for y in [r["summary"]["median_frame_ms"]] if y > 0]
    if pos and max(pos) > 20 * min(pos):  # datasets of very different cost: keep each readable
        ax.set_yscale("log")
    ax.set_title("Table 1: per-frame time against brick size")
    ax.legend(title="render brick")
    fig.tight_layout()
    fig.savefig(out)


def fig4(j, out):
    # Raycasting dwarfs the other stages on lavapipe: the right panel shows those on their own.
    rows = j["rows"]
    stages = ["raycast", "readback", "io", "decompress", "upload", "classify"]
    labels = [f"{short(r['dataset'])}\n{r['mode']}" for r in rows]
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.2))
    bottom = [0.0] * len(rows)
    for i, s in enumerate(stages):
        ys = [r["summary"]["stages_ms"][s] for r in rows]
        axs[0].bar(range(len(rows)), ys, bottom=bottom, label=s, color=f"C{i}")
        bottom = [b + y for b, y in zip(bottom, ys)]
    axs[0].set_xticks(range(len(rows)), labels, fontsize=8)
    axs[0].set_ylabel("ms over the rotation")
    axs[0].set_title("all stages")
    axs[0].legend(fontsize=7)
    w = 0.8 / (len(stages) - 1)
    for i, s in enumerate(stages[1:], start=1):
        ys = [r["summary"]["stages_ms"][s] for r in rows]
        axs[1].bar([k + (i - 1) * w for k in range(len(rows))], ys, w, label=s, color=f"C{i}")
    axs[1].set_xticks([k + w * (len(stages) - 2) / 2 for k in range(len(rows))], labels, fontsize=8)
    axs[1].set_ylabel("ms over the rotation")
    axs[1].set_title("the stages besides raycasting")
    axs[1].legend(fontsize=7)
    fig.suptitle("Figure 4: time per stage, native (32 on disk) vs rebricked (256 → 32)")
    fig.tight_layout()
    fig.savefig(out)


def fig5(j, out):
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    ax = axs[0]
    for sc, mk in (("rotation", "o-"), ("zoom", "s--")):
        for d in dict.fromkeys(r["dataset"] for r in j["by_brick"]):
            rs = [r for r in j["by_brick"] if r["dataset"] == d and r["scenario"] == sc and "error" not in r]
            if rs:
                ax.plot([r["brick"] for r in rs], [r["working_set_bytes_max"] / MB for r in rs], mk,
                        label=f"{short(d)} {sc}")
    data = {r["dataset"]: r["data_bytes"] for r in j["by_brick"]}
    for d, b in data.items():
        ax.axhline(b / MB, ls=":", c="grey")
        ax.annotate(f"data {short(d)}", (0.01, b / MB), xycoords=("axes fraction", "data"), fontsize=7,
                    color="grey", va="bottom")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    plain_log(ax)
    ax.set_xticks(sorted({r["brick"] for r in j["by_brick"]}), [str(b) for b in sorted({r["brick"] for r in j["by_brick"]})])
    ax.set_xlabel("render brick edge")
    ax.set_ylabel("working set, MiB (max over frames)")
    ax.legend(fontsize=7)
    ax = axs[1]
    for d in dict.fromkeys(r["dataset"] for r in j["by_screen"]):
        rs = [r for r in j["by_screen"] if r["dataset"] == d and "error" not in r]
        if not rs:
            continue
        ax.plot([r["pixels"] for r in rs], [r["working_set_bytes_max"] / MB for r in rs], "o-", label=short(d))
        ax.axhline(rs[0]["data_bytes"] / MB, ls=":", c="grey")
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain_log(ax)
    scr = list(dict.fromkeys((r["pixels"], r["screen"]) for r in j["by_screen"] if "error" not in r))
    ax.set_xticks([p for p, _ in scr], [s for _, s in scr])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("screen")
    ax.set_ylabel("working set, MiB")
    ax.legend(fontsize=7)
    fig.suptitle("Figure 5: working set against brick size and screen size (dotted: data size)")
    fig.tight_layout()
    fig.savefig(out)


def fig6_8(j, out):
    rows = j["rows"]
    Bs = sorted({r["disk_brick"] for r in rows})
    fig, axs = plt.subplots(1, 3, figsize=(13, 4))
    none = {r["disk_brick"]: r for r in rows if r["compression"] == "none"}
    axs[0].plot(Bs, [100 * none[b]["ghost_overhead_analytic"] for b in Bs if b in none], "o-", label="ghosts (analytic, level 0)")
    axs[0].plot(Bs, [100 * (none[b]["store_bytes"] / none[b]["raw_level0_bytes"] - 1) for b in Bs if b in none], "s--",
                label="store / raw - 1 (uncompressed, all levels)")
    axs[0].set_ylabel("overhead, %")
    axs[0].set_title("Figure 6: size overhead")
    for comp in ("none", "lz4", "zstd"):
        rs = [r for r in rows if r["compression"] == comp]
        axs[1].plot([r["disk_brick"] for r in rs], [r["io_ms"] for r in rs], "o-", label=f"{comp} I/O")
        axs[1].plot([r["disk_brick"] for r in rs], [r["decompress_ms"] for r in rs], "x:", label=f"{comp} decode")
        axs[2].plot([r["disk_brick"] for r in rs], [r["build_seconds"] for r in rs], "o-", label=comp)
    axs[1].set_ylabel("ms over a cold zoom-in")
    axs[1].set_title("Figure 7: I/O and decompression")
    axs[2].set_ylabel("seconds")
    axs[2].set_title("Figure 8: store build time")
    for ax in axs:
        ax.set_xscale("log", base=2)
        ax.set_xticks(Bs, [str(b) for b in Bs])
        ax.set_xlabel("disk brick edge")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out)


def fig9(j, out):
    # The converged pass equals itself (inf dB): drawn on a band above the finite values, so that
    # it neither hides under them nor stretches the axis. Passes differ in cost, so the same
    # curves are drawn against time as well.
    rows = j["rows"]
    finite = [v for r in rows for v in r["psnr_vs_converged"] if v != "inf"]
    top = (max(finite) if finite else 40) + 6
    timed = all("pass_end_ms" in r for r in rows)
    fig, axs = plt.subplots(1, 2 if timed else 1, figsize=(12 if timed else 7.5, 4.2), squeeze=False)
    for ai, ax in enumerate(axs[0]):
        for i, r in enumerate(rows):
            ys = [top if v == "inf" else v for v in r["psnr_vs_converged"]]
            xs = [t / 1000 for t in r["pass_end_ms"]] if ai == 1 else list(range(1, len(ys) + 1))
            c = f"C{i}"
            ax.plot(xs, ys, "o-", ms=3, c=c, label=f"{r['strategy']}: converged after pass {r['passes']}"
                    f"{'' if r['converged'] else ' (not converged)'}, {r['wall_ms'] / 1000:.1f} s")
            conv = [x for x, v in zip(xs, r["psnr_vs_converged"]) if v == "inf"]
            if conv:
                ax.plot([conv[0]], [top], "*", ms=14, c=c)
        ax.axhline(top - 3, c="grey", lw=0.6, ls=":")
        ax.text(0.02, top - 2.6, "converged (identical to the final frame)", fontsize=8, color="grey",
                transform=ax.get_yaxis_transform())
        ax.axhline(30, c="grey", lw=0.6, ls="--")
        ax.set_ylim(min(finite + [30]) - 3, top + 3)
        ax.set_ylabel("PSNR vs converged frame, dB")
        if ai == 0:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_xlabel("pass")
            ax.legend(fontsize=8, loc="lower right")
        else:
            ax.set_xlabel("seconds since the frame began")
    fig.suptitle(f"Figure 9: greedy vs global requests, {short(j.get('dataset', ''))} (covered pixels)")
    fig.tight_layout()
    fig.savefig(out)


def tf_change(j, out):
    fig, ax = plt.subplots(figsize=(7, 4))
    names = ["warm, TF unchanged", "warm, after TF change", "cold start, new TF"]
    keys = ["warm_unchanged", "after_change", "cold_start"]
    ms = [j[k]["wall_ms"] + (j["cold_init_ms"] if k == "cold_start" else 0) if k in j else 0 for k in keys]
    passes = [j[k]["passes"] if k in j else 0 for k in keys]
    bars = ax.bar(names, ms, color=["C2", "C0", "C1"])
    for b, p in zip(bars, passes):
        ax.annotate(f"{p} pass{'' if p == 1 else 'es'}", (b.get_x() + b.get_width() / 2, b.get_height()),
                    ha="center", va="bottom")
    ax.set_ylabel("ms to convergence")
    ax.set_ylim(0, max(ms) * 1.15)
    if "change_over_unchanged" in j:
        ax.set_title(f"Transfer-function change: {j['change_over_unchanged']:.1f}× the unchanged frame")
    else:
        ax.set_title("Transfer-function change")
    fig.tight_layout()
    fig.savefig(out)


def hash_size(j, out):
    rows = j["rows"]
    fig, ax = plt.subplots(figsize=(7, 4))
    hs = [r["hash_size"] for r in rows]
    ax.plot(hs, [r["requests_dropped"] for r in rows], "o-", label="requests dropped")
    ax.set_xscale("log", base=2)
    ax.set_xticks(hs, [str(h) for h in hs])
    ax.set_xlabel("hash table entries")
    ax.set_ylabel("requests dropped (frame total)")
    ax2 = ax.twinx()
    ax2.plot(hs, [r["passes"] for r in rows], "s--", c="C1", label="passes to convergence")
    ax2.set_ylabel("passes")
    drops = [r["requests_dropped"] for r in rows if r["requests_dropped"] > 0]
    if drops and max(drops) > 20 * min(drops):  # passes fall as 1/size: a straight line on log axes
        ax.set_yscale("log")
        ax2.set_yscale("log")
        plain_log(ax2)
    for r in rows:  # no point on a log axis for none dropped
        if r["requests_dropped"] == 0:
            ax.annotate("0 dropped", (r["hash_size"], ax.get_ylim()[0]), xytext=(0, 6), textcoords="offset points",
                        ha="center", fontsize=7, color="C0")
    ax.set_title("Hash-table size")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--png", help="folder for the PNGs (default: DIR)")
    a = ap.parse_args()
    outdir = a.png or a.dir
    os.makedirs(outdir, exist_ok=True)
    made = []
    for name, fn in (("table1", table1), ("fig4", fig4), ("fig5", fig5), ("fig6_8", fig6_8),
                     ("fig9", fig9), ("tf_change", tf_change), ("hash_size", hash_size)):
        j = load(a.dir, name)
        if j is None:
            continue
        path = os.path.join(outdir, name + ".png")
        fn(j, path)
        plt.close("all")
        made.append(path)
    print(json.dumps({"figures": made}))
    return 0 if made else 1


if __name__ == "__main__":
    sys.exit(main())
