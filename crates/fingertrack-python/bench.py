"""Benchmark: the Python package's track-a-recording speed against the command line's, on the
same file, in one run (requirement: Python within 1.5x of the CLI, i.e. ratio <= 1.5).

usage: bench.py [FINGERTRACK_BIN]   (after ci.sh: PYTHONPATH=target/python-ci python3 crates/fingertrack-python/bench.py)
Simulates 600 s at 120 Hz (72000 frames), calibrates, then alternately times, 3 times each:
  cli:    `fingertrack track --input track.dtrack --output result.jsonl` (process start, reading,
          tracking, writing the JSON Lines)
  python: `fingertrack.track(device, profile, "track.dtrack")` (reading, tracking, numpy arrays)
and prints the best time of each and their ratio python / cli.
"""
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import fingertrack as ft

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("FINGERTRACK_BIN", str(ROOT / "target" / "release" / "fingertrack"))

d = pathlib.Path(tempfile.mkdtemp(prefix="fingertrack-bench-"))
files = ft.simulate(d, seed=11, duration_s=600.0)
device = ft.Device.load(files["device"])
profile, _ = ft.calibrate(device, files["calibration"])
profile.save(d / "profile.toml")
cli, py = [], []
for _ in range(3):
    t = time.perf_counter()
    subprocess.run([BIN, "track", "--device", files["device"], "--profile", str(d / "profile.toml"), "--input", files["tracking"],
                    "--output", str(d / "result.jsonl")], check=True, capture_output=True)
    cli.append(time.perf_counter() - t)
    t = time.perf_counter()
    hands = ft.track(device, profile, files["tracking"])
    py.append(time.perf_counter() - t)
frames = len(hands["right"])
c, p = min(cli), min(py)
print(f"{frames} frames ({pathlib.Path(files['tracking']).stat().st_size / 1e6:.1f} MB): cli {c * 1e3:.1f} ms "
      f"({frames / c:,.0f} frames/s), python {p * 1e3:.1f} ms ({frames / p:,.0f} frames/s), ratio python/cli {p / c:.2f} "
      f"(requirement <= 1.5: {'met' if p / c <= 1.5 else 'NOT met'})")
