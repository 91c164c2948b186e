"""hil: whole missions of the real robot's code over ``radscan hil``, in real time, per board.

Each mission is two processes, as on the robot: ``radscan hil --board B`` (the thesis hardware on
ptys: ``firmware``, the ATmega328P image on simavr; ``fake``, hwio's Python board) and
``radscan scan --robot`` on the configuration it writes (preflight, plan, drive, verdict). The room
is ``--room-m`` square with 0.5 m cells and one source of ``--strength`` uSv/h at 1 m. Printed per
mission: the end state, cells visited of those required, the found source's distance from the
true one, the verdict and the robot time; and the CPU budget of the scan process, from its own
counters: CPU seconds per robot second while the robot drives (the passes' own CPU and wall
seconds, ``cpu_s`` and ``timing_s`` of ``report.json``, from the process's ``time.process_time``);
over the window from entering ``drive`` to leaving the last pass, which adds the assessments
between passes, where the robot stands while the next pass is planned (``/proc/<pid>/stat``: user +
system time of the process itself, not its children, such as the browser printing the PDF,
sampled every :data:`SAMPLE_S`, by the folder's ``state.json``); and over the whole process
(imports, the 30 s preflight count, plan, drive, report); and its peak resident memory
(``VmHWM`` of ``/proc/<pid>/status``). A Raspberry Pi 3B core is roughly 8-10x
slower than one of a desktop x86: the table scales the drive's figure by :data:`PI_FACTOR`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.common import progress, table

ROOT = Path(__file__).resolve().parents[1]
BOARDS = ("firmware", "fake")
CELL_M = 0.5
TRIGGER = 0.15
#: Seconds between two reads of the scan process's counters.
SAMPLE_S = 0.5
#: How much slower a Pi 3B core is taken to be (the issue's 8-10x, its upper end).
PI_FACTOR = 10.0
#: The goals: CPU seconds per robot second of one core while driving, peak resident MiB.
CPU_GOAL, RSS_GOAL_MIB = 0.05, 350.0
#: Longest a mission may take, s (a hung one fails the benchmark instead of hanging it).
MISSION_LIMIT_S = 1200.0
_TICKS = os.sysconf("SC_CLK_TCK")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--boards", nargs="+", default=list(BOARDS), choices=BOARDS,
                        help="the motor boards to run (default both)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3],
                        help="seeds of the missions, each board (default 1 2 3)")
    parser.add_argument("--room-m", type=float, default=2.0, help="side of the room, m")
    parser.add_argument("--strength", type=float, default=0.3,
                        help="the source, uSv/h at 1 m (default 0.3)")
    parser.add_argument("--source", type=float, nargs=2, default=[1.3, 1.2], metavar=("X", "Y"),
                        help="where the source lies, m (default 1.3 1.2)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    source = {"x": args.source[0], "y": args.source[1], "strength": args.strength}
    scenario = {"name": f"hil benchmark room {args.room_m:g} m (simulated)", "trigger": TRIGGER,
                "room": {"width_m": args.room_m, "height_m": args.room_m, "cell_m": CELL_M},
                "sources": [source]}
    report: dict[str, Any] = {"suite": "hil", "scenario": scenario, "missions": [],
                              "machine": _machine()}
    with tempfile.TemporaryDirectory(prefix="bench-hil-") as tmp:
        scenario_file = Path(tmp) / "room.json"
        scenario_file.write_text(json.dumps(scenario))
        for board in args.boards:
            for seed in args.seeds:
                progress("hil", f"{board} board, seed {seed}: a mission in real time ...")
                work = Path(tmp) / f"{board}-{seed}"
                work.mkdir()
                mission = _mission(scenario_file, work, board, seed, source)
                report["missions"].append(mission)
                progress("hil", f"  {mission['outcome']}, {mission['robot_s']:.0f} robot s, "
                                f"{mission['drive_cpu_per_s']:.4f} CPU s per robot s")
    _print(report)
    return report


def _mission(scenario: Path, work: Path, board: str, seed: int,
             source: dict[str, float]) -> dict[str, Any]:
    """One mission: the hil started, the scan run and sampled to its end, the hil stopped."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    config, out = work / "robot.toml", work / "scan"
    hil = subprocess.Popen([sys.executable, "-m", "radscan", "hil", "--scenario", str(scenario),
                            "--write-config", str(config), "--seed", str(seed), "--board", board],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    try:
        _wait_ready(hil)
        started = time.monotonic()
        with open(work / "scan.txt", "w+") as printed:  # a file: a full pipe would stall it
            scan = subprocess.Popen([sys.executable, "-m", "radscan", "scan", "--robot",
                                     str(config), "--scenario", str(scenario), "--out", str(out),
                                     "--no-db", "--seed", str(seed), "--quiet"],
                                    stdout=printed, stderr=subprocess.STDOUT, env=env)
            samples = _follow(scan, out / "state.json", started)
            rc = scan.wait()
        text = (work / "scan.txt").read_text()
    finally:
        hil.send_signal(signal.SIGINT)
        try:
            stopped, _ = hil.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            hil.kill()
            stopped, _ = hil.communicate()
    return _summary(board, seed, rc, text, out, samples, source, stopped)


def _wait_ready(hil: subprocess.Popen[str]) -> None:
    if hil.stdout is not None:
        for line in hil.stdout:  # blocks until the hil is ready, or ends if it dies
            if line.startswith("hil running"):
                return
    raise RuntimeError(f"radscan hil exited with {hil.wait()} before it was ready")


def _follow(scan: subprocess.Popen[bytes], state_file: Path, started: float
            ) -> list[tuple[float, float, int, str]]:
    """(wall s, CPU s, peak resident KiB, phase) of ``scan`` every :data:`SAMPLE_S` until it
    exits (the last sample is at most that much before its end)."""
    samples: list[tuple[float, float, int, str]] = []
    while scan.poll() is None:
        if time.monotonic() - started > MISSION_LIMIT_S:
            scan.kill()
            raise RuntimeError(f"the scan took more than {MISSION_LIMIT_S:.0f} s")
        counters = _counters(scan.pid)
        if counters is not None:
            samples.append((time.monotonic() - started, *counters, _phase(state_file)))
        time.sleep(SAMPLE_S)
    return samples


def _counters(pid: int) -> tuple[float, int] | None:
    """The CPU seconds (user + system, the process itself) and peak resident KiB of ``pid``;
    None once it is gone (or a zombie, whose memory is freed)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()  # the name in parentheses may hold spaces
    cpu = (int(fields[11]) + int(fields[12])) / _TICKS  # utime, stime (fields 14, 15)
    hwm = next((int(line.split()[1]) for line in status.splitlines()
                if line.startswith("VmHWM:")), None)
    return None if hwm is None else (cpu, hwm)


def _phase(state_file: Path) -> str:
    try:
        return str(json.loads(state_file.read_text()).get("phase", ""))
    except (OSError, ValueError):  # not written yet, or caught between write and rename
        return ""


def _summary(board: str, seed: int, rc: int, printed: str, out: Path,
             samples: list[tuple[float, float, int, str]], source: dict[str, float],
             stopped: str) -> dict[str, Any]:
    driving = [s for s in samples if s[3] in ("drive", "second_pass")]
    after = [s for s in samples if s[3] in ("decide", "done", "aborted", "failed")]
    if not driving or not after or not samples:
        raise RuntimeError(f"{board} board, seed {seed}: no drive seen (exit {rc}): {printed}")
    first, end = driving[0], after[0]
    window_s = end[0] - first[0]
    report = json.loads((out / "report.json").read_text())
    passes = ("drive", "second_pass")
    drive_cpu = sum(report["cpu_s"].get(k, 0.0) for k in passes)
    drive_s = sum(report["timing_s"].get(k, 0.0) for k in passes)
    found = [math.dist((s["x"], s["y"]), (source["x"], source["y"])) for s in report["sources"]]
    cov = report["coverage"]
    return {"board": board, "seed": seed, "exit_code": rc, "outcome": report["outcome"],
            "cells_visited": cov["cells_visited"], "cells_required": cov["cells_required"],
            "source_error_m": min(found) if found else None, "sources_found": len(found),
            "verdict": report["verdict"]["status"], "robot_s": report["duration_s"],
            "simulated": report["simulated"], "drive_wall_s": drive_s,
            "drive_cpu_s": drive_cpu, "drive_cpu_per_s": drive_cpu / drive_s,
            "assess_cpu_s": report["cpu_s"].get("assess", 0.0),
            "window_cpu_per_s": (end[1] - first[1]) / window_s,
            "process_wall_s": samples[-1][0], "process_cpu_s": samples[-1][1],
            "process_cpu_per_robot_s": samples[-1][1] / report["duration_s"],
            "peak_rss_mib": samples[-1][2] / 1024.0, "hil_stopped": stopped.strip()}


def _machine() -> dict[str, Any]:
    model = next((line.split(":", 1)[1].strip() for line in
                  Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), "unknown")
    return {"cpu": model, "cores": os.cpu_count(), "load_1min_at_start": os.getloadavg()[0]}


def _print(report: dict[str, Any]) -> None:
    rows = []
    for m in report["missions"]:
        err = "-" if m["source_error_m"] is None else f"{m['source_error_m']:.3f}"
        rows.append([m["board"], str(m["seed"]), m["outcome"],
                     f"{m['cells_visited']}/{m['cells_required']}", err, m["verdict"],
                     f"{m['robot_s']:.0f}", f"{m['drive_cpu_per_s']:.4f}",
                     f"{m['drive_cpu_per_s'] * PI_FACTOR:.3f}",
                     f"{m['window_cpu_per_s']:.4f}", f"{m['assess_cpu_s']:.1f}",
                     f"{m['process_cpu_per_robot_s']:.4f}", f"{m['peak_rss_mib']:.0f}"])
    print(table(["board", "seed", "end", "cells", "source err m", "verdict", "robot s",
                 "CPU/robot s drive", f"x{PI_FACTOR:g} (Pi 3B)", "drive + assess",
                 "assess CPU s", "CPU/robot s all", "peak RSS MiB"], rows))
    machine = report["machine"]
    print(f"CPU: user + system seconds of the `radscan scan` process itself (/proc/<pid>/stat) "
          f"per robot second; drive: the passes' own seconds; drive + assess: from entering the "
          f"drive to leaving the last pass, the planning of later passes included; all: the "
          f"whole process (imports, 30 s preflight, plan, report) over the mission's robot time. "
          f"Goals: drive <= {CPU_GOAL:.0%} of one core, peak resident < {RSS_GOAL_MIB:.0f} MiB. "
          f"Machine: {machine['cpu']}, {machine['cores']} cores, load "
          f"{machine['load_1min_at_start']:.2f} at the start; x{PI_FACTOR:g} is an estimate of a "
          f"Pi 3B core, not a measurement.")
