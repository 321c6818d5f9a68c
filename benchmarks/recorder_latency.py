"""Recorder responsiveness: time from a key press's POST /api/command to the answer carrying the new
phantom view and focus window (both PNG), over a kept-alive local HTTP connection as the page uses.

Side by side in the same run: the bare GuidewireEnv step + render, so the server's own share (PNG
encoding, JSON, HTTP) shows as the difference; with --browser also the page's own figure in headless
chromium (key press to both new frames decoded, as the page shows under "Key to view").
Target (issue 7): the view updates within 100 ms.
Last line: `command_p50_ms=.. command_p95_ms=.. command_max_ms=.. env_step_render_p50_ms=.. server_overhead_p50_ms=..
[browser_p50_ms=.. browser_p95_ms=..] target_ms=100`.
"""

from __future__ import annotations

import argparse
import http.client
import json
import tempfile
import time

import numpy as np

WRA = np.array([0.4, 0.2, 0.4])  # the paper's weighted random action for the proximal stage


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--commands", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--browser", type=int, default=0, help="also time this many key presses in headless chromium")
    args = ap.parse_args()

    from gwtool.env import GuidewireEnv
    from gwtool.recorder.server import RecorderServer
    from gwtool.recorder.session import RecordingSession

    rng = np.random.default_rng(args.seed)
    actions = rng.choice(3, size=args.commands, p=WRA)
    targets = ["prox-main", "prox-side"]

    # bare environment: step + whole-phantom render + focus window, as the server needs per press
    env = GuidewireEnv(phantom="lad2d", targets=targets, seed=args.seed, render_mode="rgb_array")
    env.reset(seed=args.seed, options={"target": targets[0]})
    bare = []
    for a in actions:
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(int(a))
        env.render()
        _ = env.last_frame
        bare.append(time.perf_counter() - t0)
        if term or trunc:
            env.reset(options={"target": targets[0]})

    with tempfile.TemporaryDirectory() as tmp:
        session = RecordingSession(env, tmp, targets, episodes_per_target=10_000, seed=args.seed)
        server = RecorderServer(session, port=0).start_background()
        host, port = server.server_address[:2]
        conn = http.client.HTTPConnection(host, port, timeout=30)

        def post(path: str, body: dict | None = None) -> dict:
            conn.request("POST", path, json.dumps(body or {}), {"Content-Type": "application/json",
                                                                 **server.client_headers()})
            return json.loads(conn.getresponse().read())

        post("/api/start")
        lat = []
        for a in actions:
            t0 = time.perf_counter()
            st = post("/api/command", {"action": int(a)})
            lat.append(time.perf_counter() - t0)
            assert st["view_png"] and st["window_png"]
            if st["status"] != "running":
                post("/api/start")
        conn.close()
        browser = _browser_latencies(server, args.browser) if args.browser else None
        server.stop()

    lat_ms, bare_ms = np.array(lat) * 1e3, np.array(bare) * 1e3
    p = lambda x, q: float(np.percentile(x, q))  # noqa: E731
    print(f"{'':28s}{'p50':>8s}{'p95':>8s}{'max':>8s}  (ms, {args.commands} commands)")
    print(f"{'env step + render':28s}{p(bare_ms, 50):8.1f}{p(bare_ms, 95):8.1f}{bare_ms.max():8.1f}")
    print(f"{'POST /api/command (+PNGs)':28s}{p(lat_ms, 50):8.1f}{p(lat_ms, 95):8.1f}{lat_ms.max():8.1f}")
    extra = ""
    if browser is not None:
        print(f"{'browser key to view':28s}{p(browser, 50):8.1f}{p(browser, 95):8.1f}{browser.max():8.1f}"
              f"  ({len(browser)} presses)")
        extra = f"browser_p50_ms={p(browser, 50):.1f} browser_p95_ms={p(browser, 95):.1f} "
    print(f"server share of p50: {p(lat_ms, 50) - p(bare_ms, 50):.1f} ms; p95/target = {p(lat_ms, 95) / 100:.2f}")
    print(f"command_p50_ms={p(lat_ms, 50):.1f} command_p95_ms={p(lat_ms, 95):.1f} command_max_ms={lat_ms.max():.1f} "
          f"env_step_render_p50_ms={p(bare_ms, 50):.1f} server_overhead_p50_ms={p(lat_ms, 50) - p(bare_ms, 50):.1f} "
          f"{extra}target_ms=100")


def _browser_latencies(server, presses: int) -> np.ndarray:
    """Press keys one at a time in headless chromium and read the page's key-to-view figure after each."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(options=opts, service=Service("/usr/bin/chromedriver"))
    keys = [Keys.ARROW_UP, Keys.ARROW_RIGHT, Keys.ARROW_UP, Keys.ARROW_DOWN]
    out = []
    try:
        driver.get(server.url)
        wait = WebDriverWait(driver, 30, poll_frequency=0.005)
        wait.until(lambda d: d.find_element("id", "status").text == "running")
        for k in range(presses):
            frame = driver.find_element("id", "window").get_attribute("data-frame")
            driver.execute_script("document.getElementById('latency').textContent = '-'")
            ActionChains(driver).send_keys(keys[k % len(keys)]).perform()
            wait.until(lambda d: d.find_element("id", "latency").text != "-"
                       and d.find_element("id", "window").get_attribute("data-frame") != frame)
            out.append(float(driver.find_element("id", "latency").text.split()[0]))
            if driver.find_element("id", "status").text != "running":
                ActionChains(driver).send_keys(Keys.ENTER).perform()
                wait.until(lambda d: d.find_element("id", "status").text == "running")
    finally:
        driver.quit()
    return np.array(out)


if __name__ == "__main__":
    main()
