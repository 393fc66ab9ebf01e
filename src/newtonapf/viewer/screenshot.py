"""Headless Chromium through playwright: open the viewer's page, wait, write a PNG.

Nothing is downloaded: the browser is the system's Chromium (Debian's ``chromium``
package, ``/usr/lib/chromium/chromium``), or the one ``NEWTONAPF_CHROMIUM`` names.
WebGL then runs in software (SwiftShader), and viser shows a toast that says so; it is
hidden before the picture is taken.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

from newtonapf.errors import InputError

CHROMIUM_CANDIDATES = ("/usr/lib/chromium/chromium", "chromium", "chromium-browser")
"""Where Chromium is looked for, in order (after ``NEWTONAPF_CHROMIUM``)."""

LAUNCH_ARGS = ("--no-sandbox", "--enable-unsafe-swiftshader")
"""Flags for a headless Chromium as root, with software WebGL."""

HIDE_TOAST = ".mantine-Notifications-root { display: none !important; }"
"""CSS that hides viser's notifications ("Software WebGL rendering detected")."""


def find_chromium() -> str | None:
    """Path of a Chromium binary, or None."""
    env = os.environ.get("NEWTONAPF_CHROMIUM")
    for c in ((env,) if env else ()) + CHROMIUM_CANDIDATES:
        path = c if os.path.isabs(c) else shutil.which(c)
        if path and os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    return None


def launch(playwright, executable: str | None = None):
    """A headless Chromium browser from a started ``sync_playwright()``.

    Raises:
        InputError: When no Chromium is installed.
    """
    exe = executable or find_chromium()
    if exe is None:
        raise InputError("--screenshot", "needs Chromium: apt-get install -y chromium "
                         "(or set NEWTONAPF_CHROMIUM to its path)")
    return playwright.chromium.launch(executable_path=exe, args=list(LAUNCH_ARGS))


def open_page(browser, url: str, width: int = 1280, height: int = 800):
    """A page of ``browser`` at ``url`` with the toast hidden."""
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(url)
    page.add_style_tag(content=HIDE_TOAST)
    return page


def check_available() -> str:
    """Refuse ``--screenshot`` before anything starts when it cannot work.

    Returns:
        The Chromium binary that will be used.

    Raises:
        InputError: Without playwright's Python client (the ``viewer`` extra installs
            it) or without a system Chromium.
    """
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        raise InputError("--screenshot", "needs playwright: pip install 'newtonapf[viewer]' "
                         "(never 'playwright install': the system chromium is used)") from None
    exe = find_chromium()
    if exe is None:
        raise InputError("--screenshot", "needs Chromium: apt-get install -y chromium "
                         "(or set NEWTONAPF_CHROMIUM to its path)")
    return exe


def capture(
    url: str,
    out: str | os.PathLike[str],
    ready: Callable[[], bool],
    prepare: Callable[[], None] | None = None,
    width: int = 1280,
    height: int = 800,
    timeout: float = 60.0,
    settle: float = 3.0,
) -> None:
    """Load ``url`` in headless Chromium and write a PNG of the page.

    Args:
        url: The viewer's address.
        out: PNG file to write.
        ready: True once the server sees the browser as a client.
        prepare: Called once the browser is a client (e.g. to place its camera).
        width: Viewport width [px].
        height: Viewport height [px].
        timeout: Longest wait for the browser to connect [s].
        settle: Wait after connecting, for software rendering to warm up [s].

    Raises:
        InputError: Without playwright or Chromium, or when the page never connects.
    """
    exe = check_available()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = launch(pw, exe)
        try:
            page = open_page(browser, url, width, height)
            end = time.monotonic() + timeout
            while not ready():
                if time.monotonic() > end:
                    raise InputError("--screenshot", f"the page at {url} did not connect")
                page.wait_for_timeout(100)
            page.screenshot()  # the first one blocks while software rendering warms up
            if prepare is not None:
                prepare()
            page.wait_for_timeout(int(settle * 1000))
            page.add_style_tag(content=HIDE_TOAST)
            page.screenshot(path=str(Path(out)))
        finally:
            browser.close()
