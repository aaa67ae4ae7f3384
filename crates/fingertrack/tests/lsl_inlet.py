"""A real LSL consumer for the `--output lsl:` test: pylsl (PyPI) resolves the stream by name,
reads its description and pulls every sample until the outlet goes away.

usage: lsl_inlet.py STREAM_NAME RESOLVE_TIMEOUT_S
Prints one JSON object: the stream's info (name, type, channel count, nominal rate, channel
format, source id), its channels and hand from the XML description, and the samples as
[lsl_time_stamp, local_clock_at_receipt, value, ...] with null for NaN.
"""
import json
import math
import sys
import time
import xml.etree.ElementTree as ET

import pylsl
from pylsl.util import LostError


def text(e, tag):
    c = e.find(tag)
    return c.text if c is not None else None


def main():
    name, timeout = sys.argv[1], float(sys.argv[2])
    found = pylsl.resolve_byprop("name", name, 1, timeout)
    if not found:
        print(json.dumps({"error": f"no stream named {name!r} within {timeout} s"}))
        return 2
    inlet = pylsl.StreamInlet(found[0], max_buflen=360, recover=False)
    info = inlet.info(timeout)
    desc = ET.fromstring(info.as_xml()).find("desc")
    channels = [{k: text(c, k) for k in ("label", "marker", "object", "type", "unit")} for c in desc.find("channels").findall("channel")]
    hand = {k: text(desc.find("hand"), k) for k in ("name", "side", "target", "fingers")}
    acquisition = {k: text(desc.find("acquisition"), k) for k in ("manufacturer", "model", "compensated_lag")}
    samples = []
    idle_since = time.time()
    while True:
        try:
            s, ts = inlet.pull_sample(timeout=0.5)
        except LostError:
            break
        if s is None:
            if time.time() - idle_since > 20.0:
                break
            continue
        idle_since = time.time()
        samples.append([ts, pylsl.local_clock()] + [None if math.isnan(v) else v for v in s])
    print(json.dumps({
        "name": info.name(), "type": info.type(), "channel_count": info.channel_count(),
        "nominal_srate": info.nominal_srate(), "channel_format": info.channel_format(),
        "source_id": info.source_id(), "channels": channels, "hand": hand,
        "acquisition": acquisition, "samples": samples,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
