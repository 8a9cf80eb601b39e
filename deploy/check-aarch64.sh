#!/usr/bin/env bash
# Resolve the slim onboard install (base + can + serial) for aarch64 Linux, Python 3.11, from
# binary wheels only, without installing anything: proves `pip install ".[onboard]"` works on
# the robot. The manylinux_2_28 tag is needed by eclipse-zenoh's aarch64 wheel (glibc >= 2.28).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
mapfile -t reqs < <("$PY" - <<'PYEOF'
import tomllib
p = tomllib.load(open("pyproject.toml", "rb"))["project"]
extras = p["optional-dependencies"]
for r in p["dependencies"] + extras["can"] + extras["serial"]:
    print(r)
PYEOF
)
target=$(mktemp -d)
trap 'rm -rf "$target"' EXIT
"$PY" -m pip install --dry-run --ignore-installed --target "$target" --only-binary=:all: \
    --platform manylinux2014_aarch64 --platform manylinux_2_28_aarch64 \
    --python-version 3.11 --implementation cp --abi cp311 --abi abi3 --abi none \
    --report "${REPORT:-/dev/stdout}" --quiet "${reqs[@]}"
