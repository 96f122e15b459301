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
stamp=".venv/.dishbot-installed"
want="$(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "dishbot setup: installing Python packages into .venv (first time takes a few minutes)" >&2
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null
  # --no-compile: pip would byte-compile every module of every package (about half of its
  # time, ~30 s of CPU); Python compiles the few hundred modules dishbot imports on first use.
  .venv/bin/python -m pip install -q --no-compile -e .
  echo "$want" > "$stamp"
fi
