"""Benchmark: how long the replay page of the main job (two runs of 120 s, 6001 steps each) takes to open.

Run with ``./dev python benchmarks/view_open.py [--repeats 5] [--stop-time 120]`` where Debian's chromium is
installed.

The two runs come from the plain loop over the core (the same numbers as the co-simulation);
the page is written once; then headless Chromium opens it ``--repeats`` times, each in a new
page, and the time from navigation to the page's ``window.replay.ready`` (data parsed, plots
drawn, first frame painted) is measured, with the time of one ``setTime`` (one frame of both
views and the four plot cursors). Medians and all repeats are printed.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from playwright.sync_api import sync_playwright  # noqa: E402

from truckapp.system import SCENARIOS, simulate_system  # noqa: E402
from truckapp.view import scene_of, write_view  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--chromium", default="/usr/bin/chromium")
    p.add_argument("--stop-time", type=float, default=120.0, help="simulated seconds per run (default 120, the main job's)")
    args = p.parse_args(argv)
    runs = {name: simulate_system(SCENARIOS[name].config, args.stop_time, SCENARIOS[name].step)
            for name in ("day_unassisted", "day_assisted")}
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        page_file = write_view(runs, scene_of(), Path(folder) / "view.html")
        written = time.perf_counter() - started
        opened, frames = [], []
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=args.chromium,
                                         args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"])
            for _ in range(args.repeats):
                page = browser.new_page(viewport={"width": 1360, "height": 1000})
                started = time.perf_counter()
                page.goto(page_file.as_uri())
                page.wait_for_function("window.replay && window.replay.ready")
                opened.append(time.perf_counter() - started)
                frames.append(page.evaluate("(() => { const t = performance.now(); window.replay.setTime(61.3); "
                                            "return performance.now() - t; })()") / 1000)
                page.close()
            browser.close()
        size = page_file.stat().st_size
    steps = len(runs["day_assisted"])
    print(f"page: 2 runs x {steps} steps, {size / 1e6:.2f} MB, written in {written:.2f} s")
    print(f"open to ready: median {statistics.median(opened):.3f} s  (all: {', '.join(f'{t:.3f}' for t in opened)})")
    print(f"one frame (setTime): median {statistics.median(frames) * 1000:.1f} ms  "
          f"(all: {', '.join(f'{t * 1000:.1f}' for t in frames)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
