"""fingertrack: optical finger tracking from Python.

Load a device file and a hand profile, calibrate a profile from a recording, track a DTrack
recording into numpy arrays (with the GIL released), or track live datagrams one at a time.
Positions are millimetres in room coordinates, angles degrees.

Example (runs as is: the simulator makes the recordings)::

    import tempfile
    import numpy as np
    import fingertrack as ft

    files = ft.simulate(tempfile.mkdtemp(), seed=1, duration_s=5.0)
    device = ft.Device.load(files["device"])
    profile, reports = ft.calibrate(device, files["calibration"])
    print(reports[0])                        # the calibration's quality report
    hands = ft.track(device, profile, files["tracking"])
    right = hands["right"]
    pip = right.angles[:, ft.FINGERS.index("index"), ft.angle_index("index", "pip")]
    print(right.joints.shape, np.nanmax(pip))  # (600, 5, 4, 3) and the largest index PIP angle
"""

import json as _json

import numpy as _np

from ._fingertrack import CalibrationReport, Device, Profile, __version__, calibrate, simulate
from ._fingertrack import Tracker as _Tracker
from ._fingertrack import _track

__all__ = [
    "FINGERS", "JOINTS", "ANGLES", "STATES", "Device", "Profile", "CalibrationReport", "HandTrack",
    "Tracker", "calibrate", "track", "simulate", "angle_index", "__version__",
]

#: Finger order of the arrays' finger axis.
FINGERS = ("thumb", "index", "middle", "ring", "little")
#: Joint names per finger, in the order of the arrays' joint axis (root to tip).
JOINTS = {f: (("cmc", "mcp", "ip", "tip") if f == "thumb" else ("mcp", "pip", "dip", "tip")) for f in FINGERS}
#: Angle names per finger, in the order of the arrays' angle axis (the thumb's last two are NaN).
ANGLES = {f: (("mcp", "ip") if f == "thumb" else ("mcp_flexion", "mcp_abduction", "pip", "dip")) for f in FINGERS}
#: Codes of ``HandTrack.states``.
STATES = {2: "measured", 1: "predicted", 0: "lost", -1: "hand not tracked", -2: "finger not on this hand"}


def angle_index(finger, angle):
    """Position of ``angle`` (e.g. ``"pip"``) of ``finger`` on the angle axis."""
    return ANGLES[finger].index(angle)


class HandTrack:
    """One hand of a tracked recording, as numpy arrays over its frames (n).

    Attributes:
        name: the hand's name in the device file.
        frames: (n,) uint64, the DTrack frame counters.
        ts: (n,) float64, the DTrack time stamps in seconds (NaN where a frame had none).
        tracked: (n,) bool, the hand target was seen.
        joints: (n, 5, 4, 3) float64, mm: fingers in ``FINGERS`` order, joints in ``JOINTS``
            order, x y z. NaN where a finger has no estimate or the hand was not tracked.
        angles: (n, 5, 4) float64, degrees, in ``ANGLES`` order; NaN as for joints and for the
            thumb's two unused entries.
        states: (n, 5) int8, see ``STATES`` (2 measured, 1 predicted, 0 lost, -1 hand not
            tracked, -2 finger not on this hand).
        confidence: (n, 5) float64, 0 to 1.
        rejected: datagrams of the recording that could not be used (counted, skipped).
    """

    def __init__(self, name, frames, ts, columns, n, rejected):
        self.name = name
        self.frames = frames
        self.ts = ts
        self.tracked = _np.frombuffer(columns["tracked"], dtype=_np.uint8).astype(bool)
        self.joints = _np.frombuffer(columns["joints"], dtype=_np.float64).reshape(n, 5, 4, 3)
        self.angles = _np.frombuffer(columns["angles"], dtype=_np.float64).reshape(n, 5, 4)
        self.states = _np.frombuffer(columns["states"], dtype=_np.int8).reshape(n, 5)
        self.confidence = _np.frombuffer(columns["confidence"], dtype=_np.float64).reshape(n, 5)
        self.rejected = rejected

    def __len__(self):
        return len(self.frames)

    def __repr__(self):
        return f"HandTrack(name={self.name!r}, frames={len(self)})"


def track(device, profile, recording, frame_rate_hz=None):
    """Tracks a DTrack recording (``.dtrack``) with the GIL released.

    Returns a dict hand name -> ``HandTrack``. ``frame_rate_hz`` is the rate assumed for frames
    without time stamps (default: the device file's ``frame_rate_hz``, else 60). Raises
    ``OSError`` when the file cannot be read and ``ValueError`` when the device and profile do
    not fit together; datagrams that cannot be parsed are skipped and counted in ``rejected``.
    """
    raw = _track(device, profile, str(recording), frame_rate_hz)
    n = raw["n"]
    frames = _np.frombuffer(raw["frames"], dtype=_np.uint64)
    ts = _np.frombuffer(raw["ts"], dtype=_np.float64)
    return {name: HandTrack(name, frames, ts, cols, n, raw["rejected"]) for name, cols in raw["hands"].items()}


class Tracker:
    """The live tracker: feed it DTrack datagrams (bytes), get each frame's result.

    ``process(datagram)`` returns the result as a dict in the JSON Lines form of
    ``fingertrack track`` (``frame``, ``ts``, ``hands`` with per finger ``state``,
    ``confidence``, ``joints``, ``angles_deg``, ``lengths_mm``). A datagram that cannot be parsed
    raises ``ValueError`` and is counted in ``rejected``; the tracker goes on with the next.
    Lines of a datagram that do not parse are skipped and counted in ``lines_rejected``.
    """

    def __init__(self, device, profile, frame_rate_hz=None):
        self._inner = _Tracker(device, profile, frame_rate_hz)

    def process(self, datagram):
        return _json.loads(self._inner.process_json(bytes(datagram)))

    @property
    def rejected(self):
        return self._inner.rejected

    @property
    def lines_rejected(self):
        return self._inner.lines_rejected
