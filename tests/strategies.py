"""Hypothesis settings and strategies shared by more than one test folder or file."""

from __future__ import annotations

from hypothesis import settings
from hypothesis import strategies as st

from hwio.framing import MAX_PAYLOAD

# the example budget of the codec and protocol properties: enough for their edge cases (empty,
# maximal and zero-filled payloads) while each folder still runs in seconds
FAST = settings(max_examples=60)

# motor-board frames: (sequence number, message type, payload)
frames = st.tuples(st.integers(0, 255), st.integers(0, 255), st.binary(max_size=MAX_PAYLOAD))
