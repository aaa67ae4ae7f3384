"""Independent check of `fingertrack export csv` / `export c3d`: reads the files back with pandas,
the `c3d` package and (when given) ezc3d, and compares every value with the result JSON Lines
(read here with the standard json module).

usage: flat_check.py RESULT.jsonl WIDE.csv LONG.csv FILE.c3d RATE_HZ [ezc3d]
Prints one JSON object with, per reader, the number of values compared and of mismatches.
CSV values must be equal as doubles; C3D values equal to the JSONL's numbers as float32.
"""
import json
import math
import sys

import numpy as np
import pandas as pd


def load(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def joints_of(finger):
    return ["cmc", "mcp", "ip", "tip"] if finger == "thumb" else ["mcp", "pip", "dip", "tip"]


def angles_of(finger):
    return ["mcp", "ip"] if finger == "thumb" else ["mcp_flexion", "mcp_abduction", "pip", "dip"]


LONG_ANGLE = {"mcp_flexion": ("mcp", "flexion_deg"), "mcp_abduction": ("mcp", "abduction_deg"),
              "pip": ("pip", "flexion_deg"), "dip": ("dip", "flexion_deg"), "ip": ("ip", "flexion_deg")}


def check_wide(lines, path):
    df = pd.read_csv(path, keep_default_na=False, na_values=[""], dtype={"hand": str, "side": str})
    rows = [(line, hand) for line in lines for hand in line["hands"]]
    out = {"rows": len(df), "expected_rows": len(rows), "values": 0, "mismatches": []}
    if len(df) != len(rows):
        return out
    for i, (line, hand) in enumerate(rows):
        r = df.iloc[i]
        def cmp(col, want):
            out["values"] += 1
            got = r[col]
            if want is None:
                ok = isinstance(got, float) and math.isnan(got)
            elif isinstance(want, str):
                ok = got == want
            elif isinstance(want, bool):
                ok = bool(got) == want
            else:
                ok = float(got) == float(want)
            if not ok and len(out["mismatches"]) < 10:
                out["mismatches"].append([i, col, str(got), str(want)])
        cmp("frame", line["frame"])
        cmp("ts", line.get("ts"))
        cmp("hand", hand["name"])
        cmp("side", hand["side"])
        cmp("tracked", hand["tracked"])
        for col in df.columns:
            if not col.endswith("_state"):
                continue
            finger = col[: -len("_state")]
            fv = hand["fingers"].get(finger) if hand["tracked"] else None
            cmp(f"{finger}_state", fv["state"] if fv else None)
            cmp(f"{finger}_confidence", fv["confidence"] if fv else None)
            has = fv is not None and "joints" in fv
            for j in joints_of(finger):
                for k, axis in enumerate("xyz"):
                    cmp(f"{finger}_{j}_{axis}", fv["joints"][j][k] if has else None)
            for a in angles_of(finger):
                cmp(f"{finger}_{a}_deg", fv["angles_deg"][a] if has else None)
    out["mismatch_count"] = len(out["mismatches"])
    return out


def check_long(lines, path):
    df = pd.read_csv(path, keep_default_na=False, na_values=[""], dtype={"hand": str, "finger": str, "state": str, "joint": str, "axis": str})
    out = {"rows": len(df), "values": 0, "mismatches": []}
    got = {}
    for r in df.itertuples(index=False):
        if isinstance(r.joint, str) and r.joint:
            got[(int(r.frame), r.hand, r.finger, r.joint, r.axis)] = (r.value, r.state, r.confidence, r.ts)
    expected = 0
    for line in lines:
        for hand in line["hands"]:
            if not hand["tracked"]:
                continue
            for finger, fv in hand["fingers"].items():
                if "joints" not in fv:
                    continue
                items = [((j, axis), fv["joints"][j][k]) for j in joints_of(finger) for k, axis in enumerate("xyz")]
                items += [(LONG_ANGLE[a] if not (finger == "thumb" and a == "mcp") else ("mcp", "flexion_deg"), fv["angles_deg"][a]) for a in angles_of(finger)]
                for (j, axis), want in items:
                    expected += 1
                    key = (line["frame"], hand["name"], finger, j, axis)
                    g = got.get(key)
                    ok = g is not None and float(g[0]) == float(want) and g[1] == fv["state"] and float(g[2]) == float(fv["confidence"])
                    ok = ok and (float(g[3]) == float(line["ts"]) if "ts" in line else ok)
                    out["values"] += 1
                    if not ok and len(out["mismatches"]) < 10:
                        out["mismatches"].append([str(key), str(g), want])
    out["value_rows"] = len(got)
    out["expected_value_rows"] = expected
    out["mismatch_count"] = len(out["mismatches"])
    return out


def expected_points(lines):
    """Labels in the writer's documented order and the JSONL value (or None) per frame."""
    hands = []
    fingers = {}
    for line in lines:
        for hand in line["hands"]:
            if hand["name"] not in fingers:
                hands.append(hand["name"])
                fingers[hand["name"]] = set()
            fingers[hand["name"]].update(hand["fingers"].keys())
    order = ["thumb", "index", "middle", "ring", "little"]
    labels = []
    for h in hands:
        for f in order:
            if f in fingers[h]:
                labels += [(h, f, j) for j in joints_of(f)]
    values = []
    for line in lines:
        by_name = {h["name"]: h for h in line["hands"]}
        frame = []
        for h, f, j in labels:
            hand = by_name.get(h)
            fv = hand["fingers"].get(f) if hand and hand["tracked"] else None
            frame.append(fv["joints"][j] if fv and "joints" in fv else None)
        values.append(frame)
    return [f"{h}_{f}_{j}" for h, f, j in labels], values


def compare_points(out, got, want):
    """got: (frames, points, 3) float array with NaN for invalid; want: JSONL values."""
    for i, frame in enumerate(want):
        for p, v in enumerate(frame):
            out["values"] += 1
            g = got[i, p]
            if v is None:
                ok = bool(np.all(np.isnan(g)))
            else:
                ok = bool(np.all(g.astype(np.float32) == np.array(v, dtype=np.float32)))
                out["max_abs_error_mm"] = max(out["max_abs_error_mm"], float(np.max(np.abs(g.astype(np.float64) - np.array(v)))))
            if not ok and len(out["mismatches"]) < 10:
                out["mismatches"].append([i, p, str(g), str(v)])
    out["mismatch_count"] = len(out["mismatches"])


def check_c3d(lines, path, rate):
    import c3d

    labels, want = expected_points(lines)
    with open(path, "rb") as f:
        r = c3d.Reader(f)
        got_labels = [s.strip() for s in r.point_labels]
        out = {"labels_equal": got_labels == labels, "points": len(got_labels), "rate_hz": float(r.point_rate),
               "units": r.get("POINT:UNITS").string_value.strip(), "values": 0, "mismatches": [], "max_abs_error_mm": 0.0}
        frames = []
        for _, points, _ in r.read_frames():
            xyz = points[:, :3].astype(np.float64).copy()
            xyz[points[:, 3] < 0] = np.nan
            frames.append(xyz)
    out["frames"] = len(frames)
    out["rate_equal"] = out["rate_hz"] == float(np.float32(rate))
    if out["labels_equal"] and len(frames) == len(want):
        compare_points(out, np.array(frames), want)
    return out


def check_ezc3d(lines, path, rate):
    import ezc3d

    labels, want = expected_points(lines)
    c = ezc3d.c3d(path)
    p = c["parameters"]["POINT"]
    pts = c["data"]["points"]  # (4, points, frames), NaN where invalid
    got = np.transpose(pts[:3], (2, 1, 0))
    out = {"labels_equal": list(p["LABELS"]["value"]) == labels, "points": pts.shape[1], "frames": pts.shape[2],
           "rate_hz": float(p["RATE"]["value"][0]), "units": p["UNITS"]["value"][0], "values": 0, "mismatches": [], "max_abs_error_mm": 0.0}
    out["rate_equal"] = out["rate_hz"] == float(np.float32(rate))
    if out["labels_equal"] and got.shape[0] == len(want):
        compare_points(out, got, want)
    return out


def main():
    jsonl, wide, long_, c3d_path, rate = sys.argv[1:6]
    lines = load(jsonl)
    rate = float(rate)
    result = {"wide": check_wide(lines, wide), "long": check_long(lines, long_), "c3d": check_c3d(lines, c3d_path, rate)}
    if len(sys.argv) > 6 and sys.argv[6] == "ezc3d":
        result["ezc3d"] = check_ezc3d(lines, c3d_path, rate)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
