"""The browser tests' chromium install (tests/browser.py `find_chromium`) when several pytest
workers ask at once on a machine without it. Seen on a fresh machine: two workers ran apt-get
side by side, the second failed on dpkg's lock ("Unable to acquire the dpkg frontend lock",
exit 100) and its browser tests were skipped. A fake apt-get on PATH fails the same way when
another copy of it is running, and "installs" a fake chromium."""

from __future__ import annotations

import os
import threading

import pytest

from tests import browser

FAKE_APT = """#!/bin/sh
# A stand-in for apt-get: fails as dpkg does when another copy holds the lock.
PATH=/usr/bin:/bin
dir=$(dirname "$0")
if ! mkdir "$dir/lock" 2>/dev/null; then
  echo "E: Unable to acquire the dpkg frontend lock ($dir/lock), is another process using it?" >&2
  exit 100
fi
echo "$@" >> "$dir/calls"
sleep 0.3
case "$*" in *install*) printf '#!/bin/sh\\n' > "$dir/chromium"; chmod +x "$dir/chromium";; esac
rmdir "$dir/lock"
"""


@pytest.fixture
def fake_apt(tmp_path, monkeypatch):
    apt = tmp_path / "apt-get"
    apt.write_text(FAKE_APT)
    apt.chmod(0o755)
    monkeypatch.setenv("PATH", str(tmp_path))      # the fake apt-get, and no chromium
    monkeypatch.setattr(browser, "NAMES", ("chromium",))
    monkeypatch.setattr(browser, "INSTALL_LOCK", str(tmp_path / "install.lock"), raising=False)
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    return tmp_path


def test_workers_asking_at_once_install_chromium_once_and_all_find_it(fake_apt):
    found, errors = [], []

    def ask():
        try:
            found.append(browser.find_chromium())
        except browser.Unavailable as exc:
            errors.append(str(exc))

    workers = [threading.Thread(target=ask) for _ in range(3)]
    for t in workers:
        t.start()
    for t in workers:
        t.join()
    assert errors == []
    assert found == [str(fake_apt / "chromium")] * 3
    calls = (fake_apt / "calls").read_text().splitlines()
    assert [c.split()[1] for c in calls] == ["update", "install"], calls   # one install, not three
    assert all(c.startswith("-oDPkg::Lock::Timeout=") for c in calls)      # apt waits for other dpkg users
