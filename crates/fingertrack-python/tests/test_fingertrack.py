"""pytest suite of the fingertrack Python package (run by crates/fingertrack-python/ci.sh).

The arrays are checked against the JSON Lines that the `fingertrack track` command line writes
for the same recording (FINGERTRACK_BIN, default target/release/fingertrack).
"""
import json
import math
import os
import pathlib
import re
import subprocess
import threading
import time

import numpy as np
import pytest

import fingertrack as ft

ROOT = pathlib.Path(__file__).resolve().parents[3]
BIN = os.environ.get("FINGERTRACK_BIN", str(ROOT / "target" / "release" / "fingertrack"))


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A simulated session (120 Hz, 10 s), its calibrated profile and the CLI's result."""
    d = tmp_path_factory.mktemp("session")
    files = ft.simulate(d, seed=7, duration_s=10.0)
    device = ft.Device.load(files["device"])
    profile, reports = ft.calibrate(device, files["calibration"])
    profile.save(d / "profile.toml")
    jsonl = d / "result.jsonl"
    subprocess.run([BIN, "track", "--device", files["device"], "--profile", str(d / "profile.toml"),
                    "--input", files["tracking"], "--output", str(jsonl)], check=True, capture_output=True)
    lines = [json.loads(l) for l in jsonl.read_text().splitlines() if l.strip()]
    return {"dir": d, "files": files, "device": device, "profile": profile, "reports": reports, "lines": lines}


def test_calibrate_returns_the_profile_and_report_as_python_objects(session):
    profile, reports = session["profile"], session["reports"]
    assert profile.hands == ["right"]
    assert len(reports) == 1 and reports[0].hand == "right"
    r = reports[0]
    assert r.frames_used > 1000
    assert [f["finger"] for f in r.fingers] == list(ft.FINGERS)
    # The simulated hand is the paper's model: each long finger's fit residual is near the
    # 0.25 mm marker noise and its length is a hand's.
    for f in r.fingers:
        assert 0.0 < f["rms_mm"] < 1.0
        assert 40.0 < f["length_mm"] < 130.0
    assert "frames used" in str(r)
    # The profile saved from Python reads back (the CLI tracks with it below).
    assert ft.Profile.load(session["dir"] / "profile.toml").hands == ["right"]


def test_tracked_arrays_equal_the_cli_jsonl(session):
    hands = ft.track(session["device"], session["profile"], session["files"]["tracking"])
    right = hands["right"]
    lines = session["lines"]
    n = len(lines)
    assert len(right) == n and n == 1200
    assert right.joints.shape == (n, 5, 4, 3) and right.angles.shape == (n, 5, 4)
    assert right.states.shape == (n, 5) and right.confidence.shape == (n, 5)
    assert right.rejected == 0
    compared = 0
    codes = {"measured": 2, "predicted": 1, "lost": 0}
    for i, line in enumerate(lines):
        assert right.frames[i] == line["frame"]
        assert abs(right.ts[i] - line["ts"]) <= 5e-7
        hand = line["hands"][0]
        assert bool(right.tracked[i]) == hand["tracked"]
        for k, name in enumerate(ft.FINGERS):
            f = hand["fingers"][name]
            assert right.states[i, k] == codes[f["state"]]
            assert abs(right.confidence[i, k] - f["confidence"]) <= 5e-4
            if "joints" not in f:
                assert np.isnan(right.joints[i, k]).all() and np.isnan(right.angles[i, k]).all()
                continue
            want = np.array([f["joints"][j] for j in ft.JOINTS[name]])
            # The JSONL has 3 decimals.
            assert np.abs(right.joints[i, k] - want).max() <= 5e-4 + 1e-9
            for a, an in enumerate(ft.ANGLES[name]):
                assert abs(right.angles[i, k, a] - f["angles_deg"][an]) <= 5e-4 + 1e-9
            compared += 1
    assert compared > 0.9 * n * 5
    right.joints[0, 0, 0, 0] = 1.0  # the arrays are the caller's, writable


def datagrams(path):
    """The datagrams of a .dtrack recording (each starts with its `fr` line)."""
    text = pathlib.Path(path).read_bytes()
    starts = [m.start() for m in re.finditer(rb"(?m)^fr ", text)]
    return [text[a:b] for a, b in zip(starts, starts[1:] + [len(text)])]


def test_the_live_tracker_gives_the_recordings_results_and_survives_bad_datagrams(session):
    grams = datagrams(session["files"]["tracking"])
    assert len(grams) == 1200
    tracker = ft.Tracker(session["device"], session["profile"])
    lines = session["lines"]
    for i, g in enumerate(grams[:300]):
        if i == 150:
            # (the tracker's frame counter is put back by the next good datagram)
            for bad in [b"", b"\xff\xfe garbage", b"fr x\r\n6d 1 [0 1.0][nan nan nan]", b"\x00" * 70000]:
                with pytest.raises(ValueError):
                    tracker.process(bad)
        r = tracker.process(g)
        assert r["frame"] == lines[i]["frame"]
        assert r["hands"] == lines[i]["hands"], f"frame {i}: the live tracker equals the CLI"
    assert tracker.rejected == 4
    # A datagram with a line that does not parse: the line is skipped and counted, the frame tracked.
    other = ft.Tracker(session["device"], session["profile"])
    assert other.process(b"fr 5\r\n6d 99999999999999999999 [\r\n")["frame"] == 5
    assert other.lines_rejected == 1 and other.rejected == 0


def test_random_datagrams_raise_value_error_or_track_never_crash(session):
    rng = np.random.default_rng(5)
    tracker = ft.Tracker(session["device"], session["profile"])
    good = datagrams(session["files"]["tracking"])[:50]
    outcomes = {"tracked": 0, "rejected": 0}
    for i in range(3000):
        g = bytearray(good[i % len(good)])
        kind = i % 3
        if kind == 0:  # random bytes
            g = rng.integers(0, 256, rng.integers(0, 600)).astype(np.uint8).tobytes()
        elif kind == 1:  # flipped bytes in a real datagram
            for p in rng.integers(0, len(g), 5):
                g[p] = rng.integers(0, 256)
        else:  # cut short
            g = g[: rng.integers(0, len(g))]
        try:
            r = tracker.process(bytes(g))
            assert "hands" in r
            outcomes["tracked"] += 1
        except ValueError:
            outcomes["rejected"] += 1
    assert outcomes["rejected"] == tracker.rejected > 900
    assert outcomes["tracked"] > 900


def test_bad_input_raises_python_exceptions(session, tmp_path):
    with pytest.raises(ValueError, match="line 1"):
        ft.Device.from_toml("not a device file")
    with pytest.raises(OSError):
        ft.Device.load(tmp_path / "missing.toml")
    with pytest.raises(OSError):
        ft.Profile.load(tmp_path / "missing.toml")
    with pytest.raises(ValueError):
        ft.Profile.from_toml("[[hand]]\nname = 3\n")
    with pytest.raises((OSError, ValueError)):
        ft.track(session["device"], session["profile"], tmp_path / "missing.dtrack")
    with pytest.raises((OSError, ValueError)):
        ft.calibrate(session["device"], tmp_path / "missing.dtrack")
    empty = tmp_path / "empty.dtrack"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="no usable datagrams"):
        ft.calibrate(session["device"], empty)
    # A device whose hand the profile does not have.
    other = ft.Device.from_toml(pathlib.Path(session["files"]["device"]).read_text().replace('name = "right"', 'name = "other"'))
    with pytest.raises(ValueError):
        ft.track(other, session["profile"], session["files"]["tracking"])
    with pytest.raises(ValueError):
        ft.Tracker(other, session["profile"])
    with pytest.raises(ValueError):
        ft.simulate(tmp_path, rate_hz=0.0)
    with pytest.raises(TypeError):
        ft.track("device", session["profile"], session["files"]["tracking"])
    # Junk datagrams inside a recording are skipped and counted; the rest is tracked.
    grams = datagrams(session["files"]["tracking"])[:100]
    mixed = tmp_path / "mixed.dtrack"
    mixed.write_bytes(b"".join(grams[:50]) + b"fr x\r\n6d 1 [0 1.0][1 2\r\n" + b"".join(grams[50:]))
    right = ft.track(session["device"], session["profile"], mixed)["right"]
    assert len(right) == 100 and right.rejected == 1


def test_the_gil_is_released_while_a_recording_is_tracked(session, tmp_path):
    files = ft.simulate(tmp_path, seed=3, duration_s=600.0, calibration_s=1.0)
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())

    t = threading.Thread(target=count)
    t.start()
    time.sleep(0.05)
    start = time.perf_counter()
    hands = ft.track(session["device"], session["profile"], files["tracking"])
    end = time.perf_counter()
    stop.set()
    t.join()
    assert len(hands["right"]) == 72000
    inside = sum(1 for x in ticks if start + 0.01 < x < end - 0.01)
    # With the GIL held for the call the thread could not run inside it at all.
    assert end - start > 0.05, "the call is long enough to tell"
    assert inside > 1000, f"the Python thread ran {inside} times during {end - start:.3f} s of tracking"


def test_the_module_docstring_example_runs():
    code = re.search(r"Example.*?::\n\n(.*?)\n\"\"\"|Example.*?::\n\n(.*)", ft.__doc__, re.S)
    block = "\n".join(l[4:] for l in (code.group(1) or code.group(2)).splitlines())
    env = {}
    exec(compile(block, "fingertrack docstring", "exec"), env)
    assert env["right"].joints.shape[1:] == (5, 4, 3)
    assert 20.0 < np.nanmax(env["pip"]) < 120.0


def test_the_python_md_example_runs(tmp_path):
    import matplotlib  # noqa: F401  (installed by ci.sh)
    doc = (ROOT / "docs" / "python.md").read_text()
    block = re.search(r"Save as `pip_angle.py`.*?```python\n(.*?)```", doc, re.S).group(1)
    script = tmp_path / "pip_angle.py"
    script.write_text(block)
    out = subprocess.run([os.sys.executable, str(script)], cwd=tmp_path, check=True, capture_output=True, text=True).stdout
    m = re.search(r"(\d+) frames, index PIP (\S+) to (\S+) degrees", out)
    assert m and int(m.group(1)) == 2400, out
    assert 30.0 < float(m.group(3)) < 120.0
    assert (tmp_path / "pip_angle.png").stat().st_size > 10_000
    assert "frames used" in out
