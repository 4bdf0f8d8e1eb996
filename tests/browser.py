"""Headless Chromium for the pages' browser tests: skipped, with the install command, where it is missing."""

import contextlib
import shutil
import tempfile

import pytest

CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
INSTALL_HINT = (
    "run `bash scripts/browser_deps.sh` (sudo apt-get install chromium chromium-driver; pip selenium)"
)
CHROMIUM_FLAGS = [  # what works as root in a container, without a display or outside network
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@contextlib.contextmanager
def chromium(window_size: str):
    """A selenium driver of a fresh headless Chromium profile; skips the test when Chromium is missing."""
    if not (CHROMIUM and CHROMEDRIVER):
        pytest.skip(f"chromium/chromedriver not installed: {INSTALL_HINT}")
    webdriver = pytest.importorskip("selenium.webdriver", reason=f"selenium not installed: {INSTALL_HINT}")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="juicer-chromium-")
    for flag in [*CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={window_size}"]:
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


class BrowserPage:
    """A local page open in the browser: its driver, a one-minute wait, and its `#status` data attributes."""

    def __init__(self, driver, url):
        from selenium.webdriver.support.ui import WebDriverWait

        self.driver, self.wait = driver, WebDriverWait(driver, 60)
        driver.get(url)

    def until(self, condition):
        return self.wait.until(lambda _: condition())

    def status(self, name):
        return self.driver.find_element("id", "status").get_attribute(f"data-{name}")
