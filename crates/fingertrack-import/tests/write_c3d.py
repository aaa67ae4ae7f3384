"""Independent C3D writer for the Rust reader's tests: writes C3D files with known points using
the `c3d` package from PyPI (c3d==0.6.0, installed by the Rust test: fingertrack-testkit), never fingertrack's code.

usage: python3 write_c3d.py OUT_DIR

Writes OUT_DIR/float.c3d (32-bit float points, POINT:SCALE -1) and OUT_DIR/int.c3d (16-bit
integer points, POINT:SCALE 0.25), both 120 Hz, first frame 5, 4 frames, 5 points, 2 analog
channels at 240 Hz (4 analog samples per frame, which a reader must skip).

Point i of frame f (f = 0..3), every value a multiple of 0.25 (exact as float32 and as
integers times 0.25):
    BASE[i] + (3.5 f, -1.25 f, 0.75 f) + (0.5 f i, 0, 0) for the finger points (i >= 3)
    BASE[i] + (3.5 f, -1.25 f, 0.75 f)                   for the target points (i < 3)
Missing (residual -1): point 3 (index_tip) in frame 0, point 4 (thumb_tip) in frame 2.
The Rust test computes the same formula itself.
"""
import sys
import os

try:
    import numpy as np
    import c3d
except ImportError as e:  # the Rust test turns this into its failure message
    sys.stderr.write("missing Python package (%s): c3d==0.6.0 (the Rust test installs it with PYTHONPATH set)\n" % e)
    sys.exit(3)

LABELS = ["hand_top", "hand_left", "hand_right", "index_tip", "thumb_tip"]
BASE = [
    (100.25, 200.5, 300.75),
    (60.0, 230.25, 290.5),
    (64.5, 198.0, -292.25),
    (150.75, 260.0, 330.0),
    (-120.5, 250.25, 310.5),
]
MISSING = {(0, 3), (2, 4)}
FRAMES = 4


def point(f, i):
    x, y, z = BASE[i]
    x, y, z = x + 3.5 * f, y - 1.25 * f, z + 0.75 * f
    if i >= 3:
        x += 0.5 * f * i
    return x, y, z


def write(path, scale):
    w = c3d.Writer(point_rate=120.0, analog_rate=240.0, point_scale=scale)
    w.set_point_labels(LABELS)
    w.set_analog_labels(["force1", "force2"])
    for f in range(FRAMES):
        pts = np.zeros((len(LABELS), 5))
        for i in range(len(LABELS)):
            pts[i, :3] = point(f, i)
            pts[i, 3] = -1.0 if (f, i) in MISSING else 0.0
        # 2 channels x 2 samples per frame, values that look nothing like points
        analog = np.full((2, 2), 1234.0 + f)
        w.add_frames([(pts, analog)])
    w.set_start_frame(5)
    with open(path, "wb") as h:
        w.write(h)


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    write(os.path.join(out, "float.c3d"), -1.0)
    write(os.path.join(out, "int.c3d"), 0.25)
    # Read back with the package's own reader: the files say what we meant.
    with open(os.path.join(out, "int.c3d"), "rb") as h:
        r = c3d.Reader(h)
        for k, (n, pts, _) in enumerate(r.read_frames()):
            assert n == 5 + k
            for i in range(len(LABELS)):
                if (k, i) not in MISSING:
                    assert tuple(pts[i, :3]) == point(k, i), (k, i, pts[i, :3])
                else:
                    assert pts[i, 3] < 0
    print("ok")


if __name__ == "__main__":
    main()
