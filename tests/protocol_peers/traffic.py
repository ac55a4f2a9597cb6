"""The deterministic traffic of the cross-process protocol test: message i of each kind, and the
reply a node gives to control query i. Both processes build the same bytes from (kind, i), so the
receiver can tell a message that arrived complete from one that did not."""

from __future__ import annotations

import numpy as np

from floejam.protocol import SCHEMA, Message

RUN = "xproc-test"
PUBLISHED = [(k.name, k.senders[0]) for k in SCHEMA.kinds.values() if k.transport == "publish"]
QUERIES = [k.name for k in SCHEMA.kinds.values() if k.transport == "query"]
NODE = "dem"  # the spawned peer plays the DEM node: it receives every published kind here


def _value(f, i: int, rows: int):
    if f.type == "text":
        return f"{f.name} {i} \u00e9\u6c34" * (i % 3)
    if f.type == "blob":
        return bytes((i + j) % 256 for j in range(i % 61))
    if f.type == "enum":
        codes = sorted(SCHEMA.enum(f.enum).values())
        return float(codes[i % len(codes)])
    if f.type == "flag":
        return float(i % 2)
    if f.type == "count":
        if f.location == "scalar":
            return float(i * 7919)
        return np.arange(rows, dtype=np.float64) + float(i % 11)
    base = np.arange(rows, dtype=np.float64)
    if f.location == "scalar":
        return (i + 0.5) * 10.0 ** ((f.id % 5) - 2)
    return (base - rows / 3) * (1.0 + i * 1e-3) * 10.0 ** (f.id % 7 - 3)


def make(kind: str, i: int, epoch: int = 0) -> Message:
    spec = SCHEMA.kind(kind)
    rows = {"section": 5 + i % 7, "pier": i % 4, "sample": 3 * (i % 5), "floe": 2 * (i % 6),
            "scalar": 1, "bytes": 0}
    values = {f.name: _value(f, i, rows[f.location]) for f in spec.fields}
    return Message(kind, RUN, epoch=epoch, window=i, iteration=i % 3, model_time_s=0.25 * i, values=values)


def reply_for(request: Message) -> Message:
    """The reply the peer gives: a snapshot for a snapshot request, else a status."""
    kind = SCHEMA.kind(request.kind).reply
    return make(kind, request.window, epoch=request.epoch)
