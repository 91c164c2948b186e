#!/bin/sh
# Every dependency of the robot's install (core, pozyx and web extras) resolves for the
# Raspberry Pi 3B (64-bit Raspberry Pi OS: manylinux_2_28_aarch64, CPython 3.11) from wheels
# alone: no compiler on the Pi. Exit 0 when it does, 1 when something has no wheel, 3 when the
# package index does not answer (then nothing was checked).
set -u
cd "$(dirname "$0")/.."
if [ -x .venv/bin/python ]; then PY=${PY:-.venv/bin/python}; else PY=${PY:-python3}; fi
deps=$("$PY" - <<'PYEOF'
import tomllib
project = tomllib.load(open("pyproject.toml", "rb"))["project"]
extras = project["optional-dependencies"]
print("\n".join(project["dependencies"] + extras["pozyx"] + extras["web"]))
PYEOF
) || exit 1
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "$deps" > "$out/requirements.txt"
# does the index answer at all? one small pure-Python wheel, nothing resolved
if ! "$PY" -m pip download --quiet --no-deps --only-binary=:all: --dest "$out/probe" \
        --platform manylinux_2_28_aarch64 --python-version 3.11 pyserial==3.5 \
        > "$out/probe.log" 2>&1; then
    echo "check_pi_wheels: the package index did not answer; nothing checked" >&2
    tail -3 "$out/probe.log" >&2
    exit 3
fi
"$PY" -m pip install --dry-run --ignore-installed --quiet --report "$out/report.json" \
    --only-binary=:all: --platform manylinux_2_28_aarch64 --platform manylinux2014_aarch64 \
    --python-version 3.11 --implementation cp --abi cp311 \
    -r "$out/requirements.txt" > "$out/log" 2>&1
rc=$?
if [ $rc -ne 0 ]; then
    echo "check_pi_wheels: a dependency has no aarch64 wheel for CPython 3.11:" >&2
    tail -5 "$out/log" >&2
    exit 1
fi
"$PY" - "$out/report.json" <<'PYEOF'
import json, sys
items = json.load(open(sys.argv[1]))["install"]
names = sorted(f"{i['metadata']['name']}=={i['metadata']['version']}" for i in items)
print(f"check_pi_wheels: {len(names)} wheels resolve for manylinux_2_28_aarch64, CPython 3.11:")
print("  " + " ".join(names))
PYEOF
