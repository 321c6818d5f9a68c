"""The recorder page in a real browser: headless Debian chromium via selenium presses keys and buttons,
the view changes, episodes end and are written, abort and finish work."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from gwtool.demo.format import episode_paths, load_episode
from gwtool.recorder.server import RecorderServer
from gwtool.recorder.session import RecordingSession

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        CHROMIUM is None or CHROMEDRIVER is None,
        reason="needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver; .ci/install.sh does it)",
    ),
    pytest.mark.timeout(120),
]

MAX_STEPS = 6


@pytest.fixture(scope="module")
def env():
    from gwtool.env import GuidewireEnv

    e = GuidewireEnv(phantom="lad2d", targets=["prox-main", "prox-side"], seed=0, render_mode="rgb_array",
                     max_steps=MAX_STEPS)
    yield e
    e.close()


@pytest.fixture(scope="module")
def driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,1000"):
        opts.add_argument(arg)
    d = webdriver.Chrome(options=opts, service=Service(CHROMEDRIVER))
    yield d
    d.quit()


@pytest.fixture()
def served(env, tmp_path):
    session = RecordingSession(env, tmp_path / "demos", ["prox-main", "prox-side"], episodes_per_target=1,
                               operator="browser-op", seed=11)
    server = RecorderServer(session, port=0).start_background()
    yield session, server
    server.stop()


def _wait(driver, predicate, timeout=20.0):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.02).until(lambda d: predicate(d))


def _text(driver, element_id):
    return driver.find_element("id", element_id).text


def test_keys_drive_the_simulator_and_episodes_are_written(served, driver):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    session, server = served
    driver.get(server.url)
    _wait(driver, lambda d: _text(d, "status") == "ready")
    assert _text(driver, "target") == "prox-main"
    body = driver.find_element("tag name", "body")

    body.send_keys(Keys.ENTER)
    _wait(driver, lambda d: _text(d, "status") == "running")
    view0 = driver.find_element("id", "view").get_attribute("src")
    window0 = driver.find_element("id", "window").get_attribute("src")
    assert view0.startswith("data:image/png;base64,") and window0.startswith("data:image/png;base64,")

    keys = [Keys.ARROW_UP, Keys.ARROW_UP, Keys.ARROW_RIGHT, Keys.SPACE, Keys.ARROW_DOWN]
    for k in keys:
        ActionChains(driver).send_keys(k).perform()
    _wait(driver, lambda d: _text(d, "step") == "5")
    assert _text(driver, "last-command") == "backward"
    assert driver.find_element("id", "view").get_attribute("src") != view0   # the phantom view changed
    assert driver.find_element("id", "window").get_attribute("src") != window0  # so did the focus window
    assert float(_text(driver, "elapsed").split()[0]) > 0.0

    # the on-screen button does the same as the key; the 6th command ends the episode (max_steps)
    driver.find_element("id", "btn-forward").click()
    _wait(driver, lambda d: _text(d, "status") == "ready" and _text(d, "target") == "prox-side")
    assert "saved episode_00001.npz" in _text(driver, "message")
    files = episode_paths(session.out_dir)
    assert [p.name for p in files] == ["episode_00001.npz"]
    ep = load_episode(files[0])
    assert ep.actions.tolist() == [0, 0, 2, 2, 1, 0]
    assert (ep.target, ep.source, ep.operator, ep.truncated, ep.terminal_reason) == (
        "prox-main", "human", "browser-op", True, "max_steps")
    assert np.all(np.diff(ep.key_times) >= 0) and ep.key_times[-1] > 0
    assert ep.frames.shape == (7, 84, 84)

    # second target: a few presses, then Escape aborts; the file goes to aborted/ and the quota stays open
    body.send_keys(Keys.ENTER)
    _wait(driver, lambda d: _text(d, "status") == "running" and _text(d, "target") == "prox-side")
    ActionChains(driver).send_keys(Keys.ARROW_UP).send_keys(Keys.ARROW_UP).perform()
    _wait(driver, lambda d: _text(d, "step") == "2")
    ActionChains(driver).send_keys(Keys.ESCAPE).perform()
    _wait(driver, lambda d: "aborted" in _text(d, "message"))
    aborted = load_episode(session.out_dir / "aborted" / "episode_00002.npz")
    assert aborted.aborted and aborted.actions.tolist() == [0, 0] and aborted.target == "prox-side"
    assert _text(driver, "target") == "prox-side"

    # 'f' finishes the session: a running episode is kept apart as aborted, nothing more is accepted
    ActionChains(driver).send_keys(Keys.ENTER).perform()
    _wait(driver, lambda d: _text(d, "status") == "running")
    ActionChains(driver).send_keys(Keys.ARROW_RIGHT).perform()
    _wait(driver, lambda d: _text(d, "step") == "1")
    ActionChains(driver).send_keys("f").perform()
    _wait(driver, lambda d: _text(d, "status") == "finished")
    assert session.finished.is_set()
    assert sorted(p.name for p in (session.out_dir / "aborted").iterdir()) == ["episode_00002.npz", "episode_00003.npz"]
    assert [p.name for p in episode_paths(session.out_dir)] == ["episode_00001.npz"]


def test_page_shows_both_views_and_progress(served, driver):
    session, server = served
    driver.get(server.url)
    _wait(driver, lambda d: _text(d, "status") == "ready")
    driver.find_element("id", "btn-start").click()
    _wait(driver, lambda d: _text(d, "status") == "running")
    _wait(driver, lambda d: d.execute_script("return document.getElementById('view').naturalWidth") > 0)
    size = driver.execute_script(
        "const v=document.getElementById('view'), w=document.getElementById('window');"
        "return [v.naturalWidth, v.naturalHeight, w.naturalWidth, w.naturalHeight, w.clientWidth];")
    h, w = session.view_rgb().shape[:2]
    assert size[:4] == [w, h, 84, 84]
    assert size[4] >= 4 * 84  # the focus window is shown scaled up
    progress = driver.find_element("id", "progress").text
    assert "prox-main: 0 / 1" in progress and "prox-side: 0 / 1" in progress
