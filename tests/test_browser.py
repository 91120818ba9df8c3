"""The generated report opened in a real browser (headless Chromium through selenium):
no console errors, every image decoded, every video loads with its run's duration and
plays, every link resolves; a screenshot is saved under the test's tmp dir.

Slow job only (the default job never collects it, so it passes on a machine without a
browser). Without Chromium and its driver the test fails with the install line; it never
skips. ``.ci/run`` installs them when missing.
"""

import json
import shutil
import time
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from smc_mj.cli import main

pytestmark = pytest.mark.slow

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
DRIVER = shutil.which("chromedriver")


def _browser():
    missing = [n for n, p in (("chromium", CHROMIUM), ("chromedriver", DRIVER)) if p is None]
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        missing.append("selenium")
    if missing:  # the slow job needs the browser: a missing one fails, it never skips
        pytest.fail(
            f"no {' or '.join(missing)}: apt-get install chromium chromium-driver "
            "(.ci/run does this as root); pip install -e '.[test]' for selenium"
        )
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--autoplay-policy=no-user-gesture-required",
        "--window-size=1200,900",
    ):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(DRIVER), options=opts)


def _wait(driver, script: str, *, timeout: float = 20.0):
    end = time.monotonic() + timeout
    while True:
        value = driver.execute_script(script)
        if value or time.monotonic() > end:
            return value
        time.sleep(0.1)


def test_the_report_in_headless_chromium(tmp_path):
    driver = _browser()  # skipped/failed before any run when there is no browser
    try:
        runs = tmp_path / "runs"
        short = ["--set", "duration=0.5", "--set", "metrics.window=[0.25,0.5]", "--set", "metrics.checks=[]"]
        assert main(["run", "ch3_pendulum_ude1_dist", *short, "--render", "--out", str(runs / "pend")]) == 0
        assert main(["run", "ch4_abs_case1_nominal", *short, "--render", "--out", str(runs / "abs")]) == 0
        assert (
            main(
                [
                    "run",
                    "ch2_ude2_sin",
                    "--set",
                    "controller.k=1e9",
                    "--set",
                    'actuators="ideal"',
                    "--out",
                    str(runs / "div"),
                ]
            )
            == 1
        )  # diverges
        assert (
            main(
                [
                    "sweep",
                    "ch2_ude1_sin_tau1ms",
                    "--vary",
                    "controller.k=3.0,5.0",
                    "--set",
                    "duration=0.2",
                    "--set",
                    "metrics.window=[0.1,0.2]",
                    "--workers",
                    "1",
                    "--out",
                    str(runs / "sw"),
                ]
            )
            == 0
        )
        page = tmp_path / "site" / "report.html"
        assert main(["report", *(str(runs / n) for n in ("pend", "abs", "div", "sw")), "--out", str(page)]) == 0
        expected = {}
        for n in ("pend", "abs"):
            v = json.loads((runs / n / "metrics.json").read_text())["video"]
            expected[json.loads((runs / n / "metrics.json").read_text())["scenario"]] = (
                v["frames"] / v["fps"],
                1.0 / v["fps"],
            )

        driver.get(page.as_uri())
        assert _wait(driver, "return document.readyState === 'complete'")
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth])"
        )
        assert len(images) >= 3 * 4 + 1  # four plots per run at least, one sweep plot
        bad = [alt for alt, done, width in images if not (done and width > 0)]
        assert not bad, f"images not decoded: {bad}"

        videos = driver.execute_script(
            "return Array.from(document.querySelectorAll('video')).map(v => v.getAttribute('src'))"
        )
        assert sorted(Path(s).stem for s in videos) == sorted(expected)
        for i, src in enumerate(videos):
            ready = _wait(driver, f"return document.querySelectorAll('video')[{i}].readyState >= 1")
            state = driver.execute_script(
                f"const v = document.querySelectorAll('video')[{i}];"
                "return [v.readyState, v.duration, v.error && v.error.code];"
            )
            assert ready and state[2] is None, (src, state)
            duration, frame = expected[Path(src).stem]
            assert abs(state[1] - duration) <= frame + 1e-9, (src, state[1], duration)
            driver.execute_script(f"document.querySelectorAll('video')[{i}].play()")
            assert _wait(driver, f"return document.querySelectorAll('video')[{i}].readyState >= 2"), src

        links = driver.execute_script(
            "return Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href'))"
        )
        assert len(links) >= 6  # the contents: tables, ledger/limits, four runs, the sweep
        for href in links:
            if href.startswith("#"):
                assert driver.execute_script("return document.getElementById(arguments[0]) !== null", href[1:]), href
            else:
                target = urlparse(href)
                path = Path(unquote(target.path)) if target.scheme == "file" else page.parent / href
                assert path.exists(), href
        assert all((page.parent / s).is_file() for s in videos)  # copied beside the page

        shot = tmp_path / "report.png"
        assert driver.save_screenshot(str(shot)) and shot.stat().st_size > 10_000
        print(f"screenshot: {shot}")
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert not errors, errors
    finally:
        driver.quit()
