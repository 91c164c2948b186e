"""hwio: decode throughput of URG-04LX scans, motor-board frames and UDP packets.

Every figure is the median (with min and max) over ``--repeats`` timings of a batch of ``--batch``
calls, divided by the batch size. The vectorised SCIP decoder runs side by side with a plain Python
line-by-line decoder (the usual way of open drivers) as the reference.
"""

from __future__ import annotations

import argparse
import struct
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

from benchmarks.common import progress, table, timed
from hwio.fakes import FakeURG
from hwio.framing import FrameDecoder, encode_frame
from hwio.motorboard import MsgType, parse_message
from hwio.scip import split_reply
from hwio.udp import RobotState, WheelCommand, decode_packet, encode_packet
from hwio.urg import URG_04LX, decode_scan

URG_BUDGET_US = 100.0
"""The issue's target for decoding one full 682-step GD scan."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=7, help="timed batches per figure (>= 5)")
    parser.add_argument("--batch", type=int, default=200, help="calls per timed batch")


def reference_decode(reply: bytes, chars: int) -> list[int]:
    """Line-by-line pure-Python SCIP decoding with check characters, for comparison."""
    lines = reply.split(b"\n")[3:-2]  # echo, status and time stamp before; two LFs after
    data = b""
    for line in lines:
        if (sum(line[:-1]) & 0x3F) + 0x30 != line[-1]:
            raise ValueError("bad check character")
        data += line[:-1]
    values = []
    for i in range(0, len(data), chars):
        v = 0
        for c in data[i : i + chars]:
            v = (v << 6) | (c - 0x30)
        values.append(v)
    return values


def _per_call(fn: Callable[[], Any], batch: int, repeats: int) -> tuple[Any, dict[str, float]]:
    def run_batch() -> Any:
        for _ in range(batch):
            out = fn()
        return out

    result, t = timed(run_batch, repeats=repeats, warmup=1)
    return result, {k: v / batch * 1e6 for k, v in t.items()}  # microseconds per call


def _urg_cases() -> list[tuple[str, str, int, int]]:
    return [
        ("GD full (682 steps)", "GD0044072500", 1, 3),
        ("GS full (682 steps)", "GS0044072500", 1, 2),
        ("GD cluster 3 (228)", "GD0044072503", 3, 3),
    ]


def run(args: argparse.Namespace) -> dict[str, Any]:
    if args.repeats < 5:
        raise SystemExit("--repeats must be >= 5: medians of at least 5 repetitions")
    fake = FakeURG(seed=0)
    fake.laser_on = True
    rows, report = [], {"repeats": args.repeats, "batch": args.batch, "cases": []}
    for name, command, cluster, chars in _urg_cases():
        progress("hwio", f"{name} ...")
        reply = fake.on_bytes(command.encode() + b"\n")

        def ours(
            reply: bytes = reply, command: str = command, cluster: int = cluster, chars: int = chars
        ) -> Any:
            status, lines = split_reply(reply, command)
            return decode_scan(lines, URG_04LX, 44, cluster, chars)

        scan, t_ours = _per_call(ours, args.batch, args.repeats)
        ref, t_ref = _per_call(partial(reference_decode, reply, chars), args.batch, args.repeats)
        if ref != scan.codes.tolist():
            raise SystemExit(f"{name}: reference and vectorised decoders disagree")
        rows.append(
            [
                name,
                len(reply),
                t_ours["median"],
                t_ours["min"],
                t_ours["max"],
                t_ref["median"],
                t_ref["median"] / t_ours["median"],
            ]
        )
        report["cases"].append(
            {
                "case": name,
                "command": command,
                "reply_bytes": len(reply),
                "values": int(scan.codes.size),
                "vectorised_us": t_ours,
                "reference_us": t_ref,
                "reply": reply.decode("ascii"),
            }
        )
    rows += _link_rows(args, report)
    print(
        table(["case", "bytes", "median us", "min us", "max us", "reference us", "speed-up"], rows)
    )
    full = report["cases"][0]["vectorised_us"]["median"]
    report["urg_full_scan_median_us"] = full
    report["urg_budget_us"] = URG_BUDGET_US
    print(
        f"\nfull GD scan decode: {full:.1f} us median (budget {URG_BUDGET_US:.0f} us): "
        f"{'within' if full <= URG_BUDGET_US else 'OVER'} budget"
    )
    return report


def _link_rows(args: argparse.Namespace, report: dict[str, Any]) -> list[list[Any]]:
    odo = [
        encode_frame(i & 0xFF, MsgType.ODOMETRY, struct.pack("<Iii", 50 * i, i, -i))
        for i in range(100)
    ]
    stream = b"".join(odo)

    def frames() -> int:
        return len([parse_message(f) for f in FrameDecoder().feed(stream)])

    key = bytes(32)  # the keyed link: the HMAC-SHA256 tag is checked on every decode
    cmd = encode_packet(1, 0.5, WheelCommand(0.05, 0.05), key=key)
    state = encode_packet(2, 0.5, RobotState(1.0, 2.0, 0.5, 0.05, 0.0, (0.5, np.nan)), key=key)
    cases = [
        (
            "encode SET_SPEED frame",
            lambda: encode_frame(1, MsgType.SET_SPEED, b"\x10\x00\x10\x00"),
            1,
        ),
        ("decode 100 odometry frames", frames, 100),
        ("decode UDP wheel command", lambda: decode_packet(cmd, key), 1),
        ("decode UDP robot state", lambda: decode_packet(state, key), 1),
    ]
    rows = []
    for name, fn, items in cases:
        progress("hwio", f"{name} ...")
        _, t = _per_call(fn, max(args.batch // items, 5), args.repeats)
        rows.append(
            [name, len(stream) if items > 1 else "-", t["median"], t["min"], t["max"], None, None]
        )
        report["cases"].append({"case": name, "items": items, "us": t})
    return rows
