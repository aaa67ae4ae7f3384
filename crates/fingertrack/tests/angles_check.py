"""Recomputes every JSONL joint angle from the joints and the profile, by docs/output.md
("Joint angles") alone, and compares with the file's `angles_deg`.

Usage: angles_check.py PROFILE.toml RESULT.jsonl
Prints one line: "compared N angles, max |difference| D deg, angles_zero Z" and exits 0 (Z the
hand lines' `angles_zero` values, each once); exits 1 on a malformed input or on a line whose
`angles_zero` is not the one docs/output.md gives for the profile (`flat_hand` exactly when its
`[hand.zero_pose]` has every long finger). The caller judges D and Z.
"""
import json
import sys
import tomllib

import numpy as np

LONG = ["index", "middle", "ring", "little"]


def unit(v):
    return v / np.linalg.norm(v)


def kabsch(src, dst):
    """R, t minimising |R src + t - dst|^2 (rows are points)."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    h = (src - cs).T @ (dst - cd)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, cd - r @ cs


def references(hand):
    """Per long finger (d, v) of the metacarpal stand-in; the thumb's k; the fixed points."""
    zero = hand.get("zero_pose")
    refs = {}
    for f in hand.get("finger", []):
        if zero is not None and any(z["name"] == f["name"] for z in zero.get("finger", [])):
            d = unit(np.array(next(z["direction"] for z in zero["finger"] if z["name"] == f["name"]), float))
            volar = np.array(zero["volar"], float)
        else:
            n = np.array(f["neutral"], float)
            d = unit(np.array([n[0], n[1], 0.0]))
            volar = np.array([0.0, 0.0, -1.0])
        v = unit(volar - volar.dot(d) * d)
        refs[f["name"]] = (d, v)
    k = None
    fixed = {f["name"]: np.array(f["mcp_mm"], float) for f in hand.get("finger", [])}
    if "thumb" in hand:
        k = -np.array(hand["thumb"]["plane_normal"], float)
        fixed["thumb"] = np.array(hand["thumb"]["cmc_mm"], float)
    return refs, k, fixed


def long_angles(j, d, v, s):
    u1, u2, u3 = unit(j[1] - j[0]), unit(j[2] - j[1]), unit(j[3] - j[2])
    e1 = np.cross(d, v)
    r = s * e1
    flex = np.degrees(np.arctan2(u1 @ v, u1 @ d))
    abd = np.degrees(np.arcsin(np.clip(u1 @ r, -1.0, 1.0)))
    x1 = unit(np.cross(e1, u1))
    pip = np.degrees(np.arctan2(u2 @ x1, u2 @ u1))
    x2 = unit(np.cross(np.cross(u1, x1), u2))
    dip = np.degrees(np.arctan2(u3 @ x2, u3 @ u2))
    return {"mcp_flexion": flex, "mcp_abduction": abd, "pip": pip, "dip": dip}


def thumb_angles(j, k):
    a, b, c = unit(j[1] - j[0]), unit(j[2] - j[1]), unit(j[3] - j[2])

    def bend(p, q):
        n = np.cross(p, q)
        m = np.linalg.norm(n)
        return np.degrees(np.arctan2(-m if n @ k < 0 else m, p @ q))

    return {"mcp": bend(a, b), "ip": bend(b, c)}


def main():
    profile = tomllib.load(open(sys.argv[1], "rb"))
    hands = {h["name"]: (h, *references(h)) for h in profile["hand"]}
    n, worst, zeros = 0, 0.0, []
    for line in open(sys.argv[2]):
        frame = json.loads(line)
        for hand in frame["hands"]:
            h = hands[hand["name"]][0]
            measured = {z["name"] for z in h.get("zero_pose", {}).get("finger", [])}
            expected = "flat_hand" if "zero_pose" in h and all(f["name"] in measured for f in h.get("finger", [])) else "hand_frame"
            if hand.get("angles_zero") != expected:
                sys.exit(f"frame {frame['frame']} hand {hand['name']}: angles_zero {hand.get('angles_zero')!r}, the profile gives {expected!r}")
            if hand["angles_zero"] not in zeros:
                zeros.append(hand["angles_zero"])
            if not hand["tracked"]:
                continue
            h, refs, k, fixed = hands[hand["name"]]
            s = 1.0 if hand["side"] == "right" else -1.0
            fingers = {name: f for name, f in hand["fingers"].items() if "joints" in f}
            names = [name for name in fixed if name in fingers]
            if len(names) < 3:
                continue
            src = np.array([fixed[name] for name in names])
            dst = np.array([fingers[name]["joints"]["cmc" if name == "thumb" else "mcp"] for name in names], float)
            r, t = kabsch(src, dst)
            for name, f in fingers.items():
                order = ["cmc", "mcp", "ip", "tip"] if name == "thumb" else ["mcp", "pip", "dip", "tip"]
                jh = [r.T @ (np.array(f["joints"][o], float) - t) for o in order]
                if name == "thumb":
                    mine = thumb_angles(jh, k)
                else:
                    d, v = refs[name]
                    mine = long_angles(jh, d, v, s)
                for key, value in mine.items():
                    diff = abs((f["angles_deg"][key] - value + 180.0) % 360.0 - 180.0)
                    worst = max(worst, diff)
                    n += 1
    print(f"compared {n} angles, max |difference| {worst:.6f} deg, angles_zero {'/'.join(zeros)}")


if __name__ == "__main__":
    main()
