"""Valid sample messages and hypothesis strategies for tests of code that speaks the protocol.

Needs hypothesis (the ``test`` extra); nothing else in the package imports this module.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from .message import Message
from .schema import SCHEMA

RUN_IDS = st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}", fullmatch=True)
FINITE = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True)


def field_values(field, rows: int):
    if field.type == "text":
        return st.text(max_size=40)
    if field.type == "blob":
        return st.binary(max_size=64)
    if field.type == "enum":
        element = st.sampled_from(sorted(SCHEMA.enum(field.enum).values())).map(float)
    elif field.type == "flag":
        element = st.sampled_from([0.0, 1.0])
    elif field.type == "count":
        element = st.integers(0, 2**53).map(float)
    else:
        element = FINITE
    if field.location == "scalar":
        return element
    return st.lists(element, min_size=rows, max_size=rows).map(lambda v: np.array(v, dtype=np.float64))


@st.composite
def messages(draw, kinds=tuple(SCHEMA.kinds)):
    """Any valid message of one of ``kinds``: every header value and field value the format allows."""
    kind = SCHEMA.kind(draw(st.sampled_from(kinds)))
    rows = {"section": draw(st.integers(0, 12)), "pier": draw(st.integers(0, 5)),
            "sample": draw(st.integers(0, 12)), "floe": draw(st.integers(0, 12))}
    values = {f.name: draw(field_values(f, rows.get(f.location, 1))) for f in kind.fields}
    return Message(
        kind.name,
        draw(RUN_IDS),
        epoch=draw(st.integers(0, 2**32 - 1)),
        window=draw(st.integers(0, 2**64 - 1)),
        iteration=draw(st.integers(0, 2**32 - 1)),
        model_time_s=draw(FINITE),
        values=values,
    )


def sample_values(kind: str, sections: int = 3, piers: int = 2, samples: int = 4,
                  floes: int = 3) -> dict:
    """Valid, simple values for every field of a kind."""
    out = {}
    for f in SCHEMA.kind(kind).fields:
        if f.type == "text":
            out[f.name] = "text"
        elif f.type == "blob":
            out[f.name] = b"\x00\x01\x02"
        elif f.type == "enum":
            out[f.name] = float(min(SCHEMA.enum(f.enum).values()))
        elif f.location == "scalar":
            out[f.name] = 1.0
        else:
            n = {"section": sections, "pier": piers, "sample": samples,
                 "floe": floes}[f.location]
            out[f.name] = np.arange(n, dtype=np.float64) + (0.0 if f.type == "count" else 0.5)
    return out


def sample_message(kind: str = "flow_state", **header) -> Message:
    head = dict(epoch=0, window=1, iteration=0, model_time_s=1.0)
    head.update(header)
    run = head.pop("run_id", "test-run")
    return Message(kind, run, values=sample_values(kind), **head)
