"""Open the run and episode reports in headless Chromium: the key elements render, images load,
the step slider works, and model text with markup is shown as text (never executed)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
from report_fixtures import EVIL

from fasteqa.rundir import episode_dir_name

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(not (CHROMIUM and DRIVER), reason="chromium / chromedriver not installed")


@pytest.fixture(scope="module")
def browser():
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="fasteqa-chromium-")
    opts = Options()
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--window-size=1280,1600",
        f"--user-data-dir={profile}",
    ):
        opts.add_argument(flag)
    opts.binary_location = CHROMIUM
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _images_loaded(driver) -> list[str]:
    """The src of every <img> that failed to load (eager-load lazy images first)."""
    return driver.execute_script(
        "var bad=[];document.querySelectorAll('img').forEach(function(i){i.loading='eager';});"
        "return Array.from(document.images).filter(function(i){return i.complete && i.naturalWidth==0;})"
        ".map(function(i){return i.getAttribute('src');});"
    )


def test_run_report_renders_and_escapes(browser, run_dir: Path, tmp_path: Path):
    from selenium.webdriver.common.by import By

    browser.get((run_dir / "report.html").as_uri())
    assert browser.title == "fasteqa run report"
    assert browser.execute_script("return window.__pwned === undefined")  # the <script> never ran
    summary = browser.find_element(By.ID, "summary").text
    # q-1 right, q-2 wrong, q-4 failed with an error: 1 of 3 multiple-choice episodes
    assert "success rate (%) 33.3" in summary and "errors 1" in summary
    cats = browser.find_element(By.ID, "categories").text
    assert "location" in cats and "attribute" in cats
    assert browser.find_element(By.ID, "category-chart").tag_name == "svg"
    assert len(browser.find_elements(By.CSS_SELECTOR, "#step-time-chart rect")) >= 2
    calls = browser.find_element(By.ID, "model-calls").text
    assert "reasoner" in calls and "tokens: total" in calls
    rows = browser.find_elements(By.CSS_SELECTOR, "#episodes tbody tr")
    assert len(rows) == 4
    assert EVIL in rows[2].text  # the hostile answer is displayed literally, as text
    assert browser.find_elements(By.CSS_SELECTOR, "#episodes tbody tr b") == []
    assert "onerror" in rows[3].text and not browser.find_elements(By.CSS_SELECTOR, "#episodes img[src='x']")
    links = [a.get_attribute("href") for a in browser.find_elements(By.CSS_SELECTOR, "#episodes a")]
    assert len(links) == 3 and all(h.endswith("/episode.html") for h in links)
    assert _images_loaded(browser) == []
    browser.save_screenshot(str(tmp_path / "run.png"))


def test_episode_report_renders_and_slider_works(browser, run_dir: Path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    browser.get((run_dir / "episodes" / episode_dir_name("q-3", 0) / "episode.html").as_uri())
    assert browser.execute_script("return window.__pwned === undefined")
    body = browser.find_element(By.TAG_NAME, "body").text
    assert EVIL in body and "Memory per target" in body and "stop decision" in body
    steps = browser.find_elements(By.CSS_SELECTOR, "section.step")
    assert len(steps) == 4
    assert [s.is_displayed() for s in steps] == [True, False, False, False]
    browser.find_element(By.TAG_NAME, "body").send_keys(Keys.ARROW_RIGHT)
    browser.find_element(By.TAG_NAME, "body").send_keys(Keys.ARROW_RIGHT)
    assert [s.is_displayed() for s in steps] == [False, False, True, False]
    assert browser.find_element(By.ID, "slabel").text == "step 3 of 4"
    assert _images_loaded(browser) == []
    gif = browser.find_element(By.CSS_SELECTOR, "img.gif")
    assert browser.execute_script("return arguments[0].naturalWidth", gif) > 100
