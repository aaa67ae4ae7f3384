"""Independent check of a BVH written by `fingertrack export bvh`: reads it with bvhio (PyPI,
bvhio==1.5.4, installed by the Rust test:
`crates/fingertrack-testkit`), poses every frame and compares each joint's world position, and the
finger tips (End Sites), with the joints of the result JSON Lines it was exported from.

usage: bvh_check.py FILE.bvh RESULT.jsonl HAND_NAME z-up|y-up
Prints one JSON object: frames, joints compared, largest and RMS error (mm). Fingers without
joints in a line, and lines with fewer than three fingers with joints, are skipped (the BVH holds
the last pose there, checked by the Rust test).
"""
import json
import math
import sys

import bvhio
import glm


def main():
    bvh_path, jsonl_path, hand_name, axes = sys.argv[1:5]
    with open(jsonl_path) as f:
        lines = [json.loads(line) for line in f if line.strip()]
    root = bvhio.readAsHierarchy(bvh_path)
    container = bvhio.readAsBvh(bvh_path, loadKeyFrames=False)

    end_sites = {}
    stack = [container.Root]
    while stack:
        j = stack.pop()
        if not j.Children:
            end_sites[j.Name] = j.EndSite
        stack.extend(j.Children)

    def to_file(p):
        # The room's up axis becomes the file's +Y: (x, y, z) -> (x, z, -y) for a Z-up room.
        return (p[0], p[2], -p[1]) if axes == "z-up" else tuple(p)

    frame_count = container.FrameCount
    if frame_count != len(lines):
        print(json.dumps({"error": f"{frame_count} BVH frames for {len(lines)} result lines"}))
        sys.exit(1)
    compared, worst, total_sq = 0, 0.0, 0.0
    for i, line in enumerate(lines):
        hand = next((h for h in line["hands"] if h["name"] == hand_name), None)
        if hand is None or not hand["tracked"]:
            continue
        # The exporter poses the root from three or more fingers' fixed joints (MCPs, CMC) and
        # holds the last pose otherwise.
        if sum(1 for f in hand["fingers"].values() if "joints" in f) < 3:
            continue
        root.loadPose(i, recursive=True)
        for joint, _, _ in root.layout():
            if joint.Name == "hand":
                continue
            finger, name = joint.Name.split("_", 1)
            expected = hand["fingers"].get(finger, {}).get("joints")
            if expected is None:
                continue
            got = [(tuple(joint.PositionWorld), expected[name])]
            if joint.Name in end_sites:
                # bvhio turns each joint's local space so that its +Y points along the bone (the
                # RestPose rotations, each relative to the parent's); the End Site offset is given
                # in the file's joint space, which at rest is aligned with the root's.
                rest = glm.quat()
                j = joint
                while j is not None:
                    rest = j.RestPose.Rotation * rest
                    j = j.Parent
                local = glm.inverse(rest) * end_sites[joint.Name]
                got.append((tuple(joint.pointToWorld(local)), expected["tip"]))
            for position, jsonl in got:
                e = math.dist(position, to_file(jsonl))
                worst = max(worst, e)
                total_sq += e * e
                compared += 1
    rms = math.sqrt(total_sq / compared) if compared else float("nan")
    print(json.dumps({"frames": frame_count, "compared": compared, "max_error_mm": worst, "rms_error_mm": rms}))


if __name__ == "__main__":
    main()
