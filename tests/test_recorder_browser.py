"""The recorder page in a real browser: headless Debian chromium via selenium presses keys and buttons,
the view changes, episodes end and are written, abort and finish work; another web site's page cannot
drive it (cross-site form POST and fetch) and neither can a DNS-rebinding host name."""

from __future__ import annotations

import shutil
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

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
ATTACKER = "attacker.test"
REBIND = "rebind.test"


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
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,1000",
                # foreign host names that resolve to this machine: an attacker's site, a DNS-rebinding name
                f"--host-resolver-rules=MAP {ATTACKER} 127.0.0.1, MAP {REBIND} 127.0.0.1",
                "--disable-features=HttpsUpgrades"):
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


# ---- other web pages ----------------------------------------------------------------------------
ATTACK_PAGE = """<!doctype html><title>cute cats</title>
<form id="f" method="POST" action="{api}start" enctype="text/plain"><input name='{{"x":"' value='"}}'></form>
<script>
(async () => {{
  // what the hostile test did: blind cross-site POSTs (no-cors needs no preflight), then a form POST
  for (const [op, body] of [["start", "{{}}"], ["command", '{{"action":"forward"}}'], ["command", '{{"action":"rotate"}}']]) {{
    try {{ await fetch("{api}" + op, {{method: "POST", mode: "no-cors", body}}); }} catch (e) {{}}
  }}
  document.getElementById("f").submit();
}})();
</script>"""


@pytest.fixture()
def attacker_site(served):
    """A page on another site (attacker.test, resolved to this machine) aimed at the recorder."""
    _, server = served
    page = ATTACK_PAGE.format(api=server.url + "api/").encode()

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(page)))
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *args):
            pass

    site = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=site.serve_forever, daemon=True).start()
    yield f"http://{ATTACKER}:{site.server_address[1]}/"
    site.shutdown()
    site.server_close()


def test_another_site_cannot_drive_the_recorder(served, attacker_site, driver):
    session, server = served
    driver.get(attacker_site)
    # the form POST navigates to the recorder's answer: the refusal, not a started episode
    _wait(driver, lambda d: d.current_url.startswith(server.url) and "cross-origin request refused" in
          d.find_element("tag name", "body").text)
    assert server.refused == 4  # 3 fetches + the form
    assert not session.running and session.state()["step"] == 0 and session.state()["status"] == "ready"
    assert not session.out_dir.exists()
    # the recorder's own page in the same browser still drives it (its Origin and token pass)
    driver.get(server.url)
    _wait(driver, lambda d: _text(d, "status") == "ready")
    driver.find_element("id", "btn-start").click()
    _wait(driver, lambda d: _text(d, "status") == "running")
    assert server.refused == 4


def test_dns_rebinding_host_is_refused(served, driver):
    session, server = served
    port = server.server_address[1]
    rebound = f"http://{REBIND}:{port}/"  # a site whose name now resolves to 127.0.0.1: same origin as its page
    driver.get(rebound)
    body = driver.find_element("tag name", "body").text
    assert "is not this recorder's address" in body and server.token not in driver.page_source
    status = driver.execute_async_script(
        "const done = arguments[arguments.length - 1];"
        "fetch('/api/start', {method: 'POST', body: '{}'}).then(r => done(r.status), e => done(String(e)));")
    assert status == 403
    assert not session.running and server.refused >= 2  # the page (and its favicon), the POST
    driver.get(server.url)
    _wait(driver, lambda d: _text(d, "status") == "ready")
