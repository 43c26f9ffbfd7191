#!/usr/bin/env python3
"""bench/record.py's table from a sample record: rows keep their own run, targets are judged from
the JSON, text outside the markers survives, and a record that lacks a figure says so."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "bench"))
import record  # noqa: E402


def slurp(path):
    with open(path) as f:
        return f.read()


def spit(path, text):
    with open(path, "w") as f:
        f.write(text)


def entry(commit, date, results, runs=None, load=1.5):
    return {"commands": ["gridleap bench x"], "results": results, "runs": runs or [], "commit": commit,
            "dirty": False, "date": date, "machine": {"cpu": "Test CPU", "cores": 2},
            "load_avg": [[load, 1, 1], [load / 2, 1, 1]]}


SAMPLE = {"benches": {
    "serve_interaction": entry("aaaaaaa", "2026-12-17 22:00Z", [{
        "updates": 20, "updates_never_shown": 1,
        "update_to_first_frame_ms": {"p50": 151.0, "p90": 170.0, "max": 200.0}}]),
    "serve_memory": entry("bbbbbbb", "2026-12-18 00:10Z", [{}, {}],
                          runs=[{"peak_rss_mb": 400.0}, {"peak_rss_mb": 560.0}], load=4.0),
    "modes": entry("ccccccc", "2026-12-17 23:00Z", [
        {"scenarios": [{"summary": {"median_warm_frame_ms": 800.0, "samples": 42e6}}]},
        {"scenarios": [{"summary": {"median_warm_frame_ms": 1100.0, "samples": 29e6}}]},
        {"scenarios": [{"summary": {"median_warm_frame_ms": 1300.0, "samples": 90e6}}]},
        {"scenarios": [{"summary": {"median_warm_frame_ms": 49.0, "samples": 2e5}}]}]),
    "soak": entry("ddddddd", "2026-12-17 23:30Z", [{"wrong": "shape"}]),
}}


class RecordTable(unittest.TestCase):
    def rows(self, text):
        return [l for l in text.splitlines() if l.startswith("| ") and not l.startswith("| what")]

    def test_rows_judge_targets_and_name_their_run(self):
        rows = self.rows(record.table(SAMPLE))
        inter = next(r for r in rows if r.startswith("| interaction"))
        self.assertIn("median 151 ms", inter)
        self.assertIn("19 of 20 shown", inter)
        self.assertIn("**not met**", inter)  # 151 > 150
        self.assertIn("2026-12-17 22:00Z, Test CPU ×2, aaaaaaa, load 1.5", inter)
        mem = next(r for r in rows if r.startswith("| server memory"))
        self.assertIn("**1.40×**", mem)  # 560 / 400
        self.assertIn("| met |", mem)
        self.assertIn("bbbbbbb, load 4.0", mem)
        iso = next(r for r in rows if "isosurface" in r)
        self.assertIn("1.38× DVR", iso)  # 1100 / 800
        self.assertIn("| met |", iso)
        mip = next(r for r in rows if "MIP" in r)
        self.assertIn("1.62× DVR", mip)
        self.assertIn("**not met**", mip)
        sl = next(r for r in rows if "slice" in r)
        self.assertIn("| met |", sl)  # 49 < 50

    def test_a_record_without_its_figures_says_so(self):
        rows = self.rows(record.table(SAMPLE))
        soak = next(r for r in rows if r.startswith("| soak"))
        self.assertIn("lacks a figure", soak)
        self.assertIn("ddddddd", soak)

    def test_write_table_keeps_the_page_around_the_markers(self):
        with tempfile.TemporaryDirectory() as d:
            md = os.path.join(d, "b.md")
            spit(md, f"# title\nintro\n{record.BEGIN}\nold table\n{record.END}\nafter\n")
            record.write_table(SAMPLE, md)
            text = slurp(md)
            self.assertTrue(text.startswith("# title\nintro\n"))
            self.assertTrue(text.endswith(f"{record.END}\nafter\n"))
            self.assertNotIn("old table", text)
            self.assertEqual(len(self.rows(text)), 1 + 1 + 4 + 1)

    def test_table_only_from_a_record_file_and_bad_names(self):
        with tempfile.TemporaryDirectory() as d:
            rec, md = os.path.join(d, "r.json"), os.path.join(d, "b.md")
            spit(rec, json.dumps(SAMPLE))
            spit(md, f"{record.BEGIN}\n{record.END}\n")
            script = os.path.join(ROOT, "bench", "record.py")
            p = subprocess.run([sys.executable, script, "--table-only", "--out", rec, "--table", md],
                               capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stderr)
            self.assertIn("aaaaaaa", slurp(md))
            p = subprocess.run([sys.executable, script, "--only", "nosuch", "--out", rec, "--table", md],
                               capture_output=True, text=True)
            self.assertNotEqual(p.returncode, 0)
            self.assertIn("'nosuch' is neither a bench nor a group", p.stderr)
            spit(rec, "{not json")
            p = subprocess.run([sys.executable, script, "--table-only", "--out", rec, "--table", md],
                               capture_output=True, text=True)
            self.assertNotEqual(p.returncode, 0)
            self.assertIn("r.json: not valid JSON", p.stderr)

    def test_import_row_takes_another_run(self):
        zarr = {"source": "procedural:mandelbulb?size=2048 -> OME-Zarr v3", "frame": "1920x1080",
                "all_converged": True, "passes": 9.0, "first_converged_ms": 61000.0,
                "transport": {"requests": 3000, "bytes": 90e6}, "peak_rss_mb": 1500.0,
                "export": {"seconds": 2100.0, "reused": False}, "commit": "eeeeeee"}
        with tempfile.TemporaryDirectory() as d:
            rec, md, run = (os.path.join(d, n) for n in ("r.json", "b.md", "run.json"))
            spit(run, json.dumps(zarr))
            spit(md, f"{record.BEGIN}\n{record.END}\n")
            script = os.path.join(ROOT, "bench", "record.py")
            p = subprocess.run([sys.executable, script, "--gridleap", "/bin/true", "--only", "",
                                "--import-row", f"zarr_scale={run}", "--out", rec, "--table", md],
                               capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stderr)
            line = next(l for l in slurp(md).splitlines() if l.startswith("| OME-Zarr"))
            self.assertIn("peak RSS 1500 MiB", line)
            self.assertIn("| met |", line)
            self.assertIn("eeeeeee, imported", line)
            self.assertEqual(json.loads(slurp(rec))["benches"]["zarr_scale"]["imported"], run)
            p = subprocess.run([sys.executable, script, "--gridleap", "/bin/true", "--only", "",
                                "--import-row", f"nosuch={run}", "--out", rec, "--table", md],
                               capture_output=True, text=True)
            self.assertNotEqual(p.returncode, 0)
            self.assertIn("is not NAME=PATH", p.stderr)

    def test_groups(self):
        self.assertEqual(record.expand("serve"), record.GROUPS["serve"])
        self.assertNotIn("peers", record.expand("quick"))
        self.assertNotIn("zarr_scale", record.expand("all"))
        self.assertEqual(record.expand("modes,serve_memory,modes"), ["modes", "serve_memory"])


if __name__ == "__main__":
    unittest.main()
