"""Headless Chromium for the tests that render pages (Debian's package; the tests skip
with a message where it is absent or does not start)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
# the flags this machine needs (its closed network; a fresh profile per test)
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")


def browser() -> str:
    """The browser's path, or skip the test."""
    for name in NAMES:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no headless browser found (chromium, chromium-browser, google-chrome): "
                "on Debian `apt-get update && apt-get install -y chromium`")


def flags(profile: Path, *extra: str) -> list:
    return [*FLAGS, *extra, f"--user-data-dir={profile}"]


def dump_dom(path: str, args: list, url: str) -> str:
    """The page's DOM after its scripts ran (``--dump-dom``), or skip the test."""
    try:
        dom = subprocess.run([path, *args, "--dump-dom", url], capture_output=True, text=True, timeout=90)
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"{path} could not be run headless: {exc}")
    if dom.returncode != 0 and not dom.stdout:
        pytest.skip(f"{path} failed (exit {dom.returncode}): {dom.stderr.strip().splitlines()[-1:]}")
    return dom.stdout
