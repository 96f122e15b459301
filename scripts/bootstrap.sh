#!/usr/bin/env bash
# Creates everything dishbot needs on a fresh Debian 12 machine: the Debian package
# libusb-1.0-0 (open3d's wheel links it), the virtual environment .venv and the Python
# packages. Idempotent and quick when nothing changed. Sourced by run.sh and test.sh.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

if ! PATH="$PATH:/sbin:/usr/sbin" ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
    echo "dishbot setup: installing the Debian package libusb-1.0-0 (open3d needs it)" >&2
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0) >/dev/null
  else
    echo "dishbot setup: open3d needs libusb-1.0.so.0. Install it first, as root:" >&2
    echo "    apt-get install libusb-1.0-0      (Debian/Ubuntu)" >&2
    exit 2
  fi
fi

PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "dishbot setup: creating .venv with $($PY --version)" >&2
  "$PY" -m venv .venv
fi
# A caller may set DISHBOT_WARM, an array of Python snippets that compile numba's kernels
# (test.sh does): they need only the packages in KERNEL_PACKAGES, so on a first install they
# start as soon as those are in, and compile while pip installs the rest (Drake, Open3D, ...).
# Their process ids are left in DISHBOT_WARM_PIDS for the caller to wait for.
KERNEL_PACKAGES=(numpy numba scipy pyyaml opencv-python-headless)
DISHBOT_WARM_PIDS=()
start_warm() {
  local code
  for code in ${DISHBOT_WARM[@]+"${DISHBOT_WARM[@]}"}; do
    .venv/bin/python -c "$code" & DISHBOT_WARM_PIDS+=($!)
  done
}
stamp=".venv/.dishbot-installed"
want="$(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "dishbot setup: installing Python packages into .venv (first time takes a few minutes)" >&2
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null
  # --no-compile: pip would byte-compile every module of every package (about half of its
  # time, ~30 s of CPU); Python compiles the few hundred modules dishbot imports on first use.
  # First the kernels' packages, with pyproject.toml's version ranges; the rest is then
  # installed with those versions held, so nothing changes under a kernel being compiled.
  mapfile -t kernel_reqs < <(.venv/bin/python - "${KERNEL_PACKAGES[@]}" <<'PYEOF'
import re, sys, tomllib
deps = tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]
names = {re.match(r"[A-Za-z0-9_.-]+", d).group(0).lower(): d for d in deps}
for name in sys.argv[1:]:
    print(names[name])
PYEOF
  )
  .venv/bin/python -m pip freeze --exclude-editable | sort > .venv/.dishbot-before
  .venv/bin/python -m pip install -q --no-compile "${kernel_reqs[@]}"
  # What that installed or changed is held (other packages may still be upgraded).
  .venv/bin/python -m pip freeze --exclude-editable | sort | comm -13 .venv/.dishbot-before - \
    > .venv/.dishbot-kernel-packages
  start_warm
  .venv/bin/python -m pip install -q --no-compile -c .venv/.dishbot-kernel-packages -e .
  echo "$want" > "$stamp"
else
  start_warm
fi
