"""Running relief-serve and driving its page headless: shared by its browser test and its benchmark.

Needs Debian's chromium and chromium-driver (``apt-get install chromium chromium-driver``) and
selenium (the dev extra); WebGL runs in software (SwiftShader).
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path


def start_server(*args: str, timeout_s: float = 30.0) -> tuple[subprocess.Popen, str]:
    """``relief-serve`` (with ``args``) on a free port of 127.0.0.1, answering; returns the
    process and its URL."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    command = [str(Path(sys.executable).with_name("relief-serve")), "--port", str(port), *args]
    # Its output goes to a file, not to pipes nobody reads (a server that wrote more than a
    # pipe holds would block; pipes left open also warned at every test's end).
    with tempfile.TemporaryFile("w+") as log:
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, text=True)
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"{url}/api/defaults", timeout=1):
                    return process, url
            except OSError:
                if process.poll() is not None:
                    break
                time.sleep(0.2)
        process.kill()
        process.wait()
        log.seek(0)
        raise RuntimeError(f"relief-serve did not start: {log.read()}")


def children(pid: int) -> list[int]:
    """The child processes of ``pid`` (Linux /proc)."""
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            continue
    return found


def memory_bytes(pid: int) -> int:
    """Resident memory of ``pid`` and its children, bytes (Linux /proc)."""
    total = 0
    for process in [pid, *children(pid)]:
        try:
            status = Path(f"/proc/{process}/status").read_text()
        except OSError:
            continue
        total += next(int(line.split()[1]) * 1024 for line in status.splitlines() if line.startswith("VmRSS:"))
    return total


def browser_available() -> bool:
    return bool(shutil.which("chromium") and shutil.which("chromedriver"))


def headless_chromium():
    """A selenium driver of headless chromium, 1400x1000, with software WebGL."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,1000",
                     "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-background-networking"):
        options.add_argument(argument)
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)


def open_page(browser, url: str) -> None:
    """Load the page and wait until it has its settings from the server."""
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get(url)
    # The form is built from /api/defaults: the style control exists once they have come.
    WebDriverWait(browser, 120).until(
        lambda d: d.execute_script("const s = document.getElementById('style'); return s ? s.options.length : 0") > 0
    )


def upload_and_wait(browser, photo: Path, *, timeout_s: float = 300.0) -> str:
    """Choose ``photo`` in the page's file input; wait until it is shown or failed; its status."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    browser.execute_script("delete document.body.dataset.shown; delete document.body.dataset.status")
    browser.find_element(By.ID, "file").send_keys(str(photo))
    # A slow poll: each one is a round trip through chromedriver, CPU the relief worker needs.
    WebDriverWait(browser, timeout_s, poll_frequency=0.25).until(
        lambda d: d.execute_script("return document.body.dataset.shown || document.body.dataset.status == 'failed'"))
    return browser.execute_script("return document.body.dataset.status")


def page_seconds(browser) -> float:
    """The page's own time from the last file chosen to its mesh shown (its performance marks)."""
    return browser.execute_script("""
        const at = (name) => performance.getEntriesByName(name).at(-1).startTime;
        return (at("shown") - at("chosen")) / 1000;""")
