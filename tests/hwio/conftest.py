"""Fixtures of the hwio tests: the firmware's protocol code built with the host's g++."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
SOURCES = [
    FIRMWARE / "host" / "harness.cpp",
    FIRMWARE / "radscan_motor" / "link.cpp",
    FIRMWARE / "radscan_motor" / "board.cpp",
]


class Harness:
    """Line-by-line conversation with firmware/host/harness.cpp."""

    def __init__(self, exe: Path) -> None:
        self._proc = subprocess.Popen(
            [str(exe)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1
        )

    def ask(self, line: str, replies: int = 1) -> list[str]:
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._proc.stdin.write(line + "\n")
        self._proc.stdin.flush()
        return [self._proc.stdout.readline().rstrip("\n") for _ in range(replies)]

    def decode(self, wire: bytes) -> list[str]:
        """Feed bytes to the C++ FrameDecoder; its R/X lines up to the end marker."""
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._proc.stdin.write(f"D {wire.hex() or '-'}\n")
        self._proc.stdin.flush()
        lines = []
        while (line := self._proc.stdout.readline().rstrip("\n")) != ".":
            lines.append(line)
        return lines

    def close(self) -> None:
        if self._proc.stdin is not None:
            self._proc.stdin.close()
        self._proc.wait(timeout=5)


@pytest.fixture(scope="session")
def harness_exe(tmp_path_factory: pytest.TempPathFactory) -> Path:
    gxx = shutil.which("g++")
    if gxx is None:
        pytest.skip("g++ is not installed; the firmware's C++ cannot be built")
    exe = tmp_path_factory.mktemp("firmware") / "harness"
    # no exceptions, no RTTI: what the AVR build allows
    flags = [
        "-std=c++11",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-pedantic",
        "-O1",
        "-Wconversion",
        "-fno-exceptions",
        "-fno-rtti",
    ]
    cmd = [gxx, *flags, f"-I{FIRMWARE / 'radscan_motor'}", *map(str, SOURCES), "-o", str(exe)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="session")
def make_harness(harness_exe: Path) -> type[Harness]:
    """Start a fresh harness process: ``with make_harness(...)`` is not needed, call ``close()``."""
    return lambda: Harness(harness_exe)  # type: ignore[return-value]


@pytest.fixture()
def harness(harness_exe: Path) -> Iterator[Harness]:
    h = Harness(harness_exe)
    yield h
    h.close()
