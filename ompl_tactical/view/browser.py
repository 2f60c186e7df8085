"""The viewer's page in headless Chromium (Debian's ``/usr/bin/chromium`` driven by Playwright,
``pip install 'ompl_tactical[browser]'``): load time, console errors, screenshots. What the
browser tests and ``benchmarks/viewer.py`` use."""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..errors import OutputError

__all__ = ["HeadlessPage", "CHROMIUM", "CHROMIUM_ARGS", "browser_missing"]

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
#: Headless on a closed network: the background-networking flags stop Chromium's refused
#: connections; no sandbox as root; no GPU (WebGL falls back to SwiftShader).
CHROMIUM_ARGS = ("--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync")
#: True once the page's plotly graph has laid out its 3-D scene and made its WebGL canvas.
_RENDERED = ("() => { const g = document.getElementById('view'); "
             "return !!(g && g._fullLayout && g._fullLayout.scene && g.querySelector('canvas')); }")


def browser_missing() -> str | None:
    """Why the browser cannot run here (the reason a test skips with), or None."""
    if not Path(CHROMIUM).exists():
        return f"{CHROMIUM} is absent: install Debian's chromium (make test does) or set CHROMIUM"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed: pip install 'ompl_tactical[browser]' (make test does)"
    return None


class HeadlessPage:
    """``with HeadlessPage(html) as page:`` the page loaded and rendered; ``page.load_s`` the
    seconds from navigation to a rendered 3-D scene, ``page.errors`` console errors and page
    errors, ``page.page`` the Playwright page."""

    def __init__(self, html: str | Path, viewport=(1280, 860), timeout_s: float = 60.0):
        reason = browser_missing()
        if reason:
            raise OutputError(reason)
        self.html, self.viewport, self.timeout_s = Path(html), viewport, timeout_s
        self.errors: list[str] = []

    def __enter__(self) -> HeadlessPage:
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        try:
            self.browser = self._pw.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True)
            self.page = self.browser.new_page(viewport={"width": self.viewport[0], "height": self.viewport[1]})
            self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
            self.page.on("pageerror", lambda e: self.errors.append(str(e)))
            t0 = time.perf_counter()
            self.page.goto(self.html.resolve().as_uri())
            self.page.wait_for_function(_RENDERED, timeout=self.timeout_s * 1000)
            self.load_s = time.perf_counter() - t0
            self.page.wait_for_timeout(300)  # the first WebGL frame
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        browser = getattr(self, "browser", None)
        if browser is not None:
            browser.close()
        self._pw.stop()

    def js(self, expression: str):
        return self.page.evaluate(expression)

    def shot(self, path: str | Path | None = None) -> bytes:
        """A PNG of the graph (written to ``path`` too when given)."""
        return self.page.locator("#view").screenshot(path=None if path is None else str(path))
