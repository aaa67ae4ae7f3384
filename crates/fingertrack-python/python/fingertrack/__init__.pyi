"""Type stubs of the fingertrack package (see the module docstring for an example)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
FINGERS: Tuple[str, str, str, str, str]
JOINTS: Dict[str, Tuple[str, str, str, str]]
ANGLES: Dict[str, Tuple[str, ...]]
STATES: Dict[int, str]

_Path = Union[str, PathLike[str]]

def angle_index(finger: str, angle: str) -> int: ...

class Device:
    """A device file: hands, targets, fingers, time slots."""
    @staticmethod
    def load(path: _Path) -> Device: ...
    @staticmethod
    def from_toml(text: str) -> Device: ...
    @property
    def hands(self) -> List[str]: ...
    @property
    def frame_rate_hz(self) -> Optional[float]: ...

class Profile:
    """A hand profile: the calibrated geometry of each hand."""
    @staticmethod
    def load(path: _Path) -> Profile: ...
    @staticmethod
    def from_toml(text: str) -> Profile: ...
    def to_toml(self) -> str: ...
    def save(self, path: _Path) -> None: ...
    @property
    def hands(self) -> List[str]: ...

class CalibrationReport:
    """One hand's calibration quality report; ``str(report)`` is the printed report."""
    hand: str
    frames_used: int
    frames_without_target: int
    points_ignored: int
    up_conditioning: float
    fingers: List[Dict[str, Any]]
    text: str

class HandTrack:
    name: str
    frames: npt.NDArray[np.uint64]
    ts: npt.NDArray[np.float64]
    tracked: npt.NDArray[np.bool_]
    joints: npt.NDArray[np.float64]
    angles: npt.NDArray[np.float64]
    states: npt.NDArray[np.int8]
    confidence: npt.NDArray[np.float64]
    rejected: int
    def __len__(self) -> int: ...

class Tracker:
    rejected: int
    lines_rejected: int
    def __init__(self, device: Device, profile: Profile, frame_rate_hz: Optional[float] = ...) -> None: ...
    def process(self, datagram: bytes) -> Dict[str, Any]: ...

def calibrate(device: Device, recording: _Path) -> Tuple[Profile, List[CalibrationReport]]: ...
def track(device: Device, profile: Profile, recording: _Path, frame_rate_hz: Optional[float] = ...) -> Dict[str, HandTrack]: ...
def simulate(out_dir: _Path, seed: int = ..., duration_s: float = ..., rate_hz: float = ..., calibration_s: float = ...) -> Dict[str, str]: ...
