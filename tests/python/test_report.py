"""The HTML report (--report) in headless Chromium, as a user opens it: every plot renders with
non-empty geometry, the file makes no external request and holds no script, and a screenshot is
saved as a test artefact (build/test-artifacts/report.png)."""

import json
import os
import re
import shutil
import subprocess
import tempfile

import pytest

SOURCE = os.environ.get("IMUALIGN_SOURCE", os.path.join(os.path.dirname(__file__), "..", ".."))
CLI = os.environ.get("IMUALIGN_CLI", os.path.join(SOURCE, "build", "imualign"))
ARTIFACTS = os.environ.get("IMUALIGN_ARTIFACTS", os.path.join(os.path.dirname(CLI), "test-artifacts"))
SIMULATED = os.path.join(SOURCE, "examples", "simulated")
BROAD_EXAMPLE = os.path.join(SOURCE, "examples", "broad", "07_undisturbed_fast_rotation_B.hdf5")

MEASURE = """
<script>
window.addEventListener('load', () => {
  const out = [];
  for (const svg of document.querySelectorAll('svg.plot')) {
    const box = svg.getBoundingClientRect();
    let drawn = 0, length = 0;
    for (const p of svg.querySelectorAll('path.series')) { length += p.getTotalLength(); drawn += 1; }
    const dots = svg.querySelectorAll('g.series circle').length;
    out.push({title: svg.getAttribute('aria-label'), width: box.width, height: box.height, paths: drawn, length: length, dots: dots});
  }
  const pre = document.createElement('pre');
  pre.id = 'measured';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>
"""


def page_requests(netlog_path):
    """URLs the page asked for (not file: or data:), from Chromium's network log. The browser's own
    background requests (updates, accounts) carry no origin as their initiator and are not the page's."""
    with open(netlog_path, encoding="utf-8", errors="replace") as f:
        log = json.load(f)
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = []
    for event in log["events"]:
        params = event.get("params", {})
        if event["type"] != start or "url" not in params:
            continue
        if params.get("initiator", "not an origin") == "not an origin":
            continue
        if not params["url"].startswith(("file:", "data:", "about:")):
            urls.append(params["url"])
    return urls


def chromium():
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.skip("no chromium (scripts/setup.sh installs Debian's chromium)")
    return path


def headless(browser, *args):
    return subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--disable-background-networking", "--disable-component-update", "--no-first-run",
                           "--disable-sync", "--disable-default-apps", "--mute-audio", *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("imu,optical,name", [
    (os.path.join(SIMULATED, "imu.csv"), os.path.join(SIMULATED, "optical.csv"), "report"),
    (BROAD_EXAMPLE, BROAD_EXAMPLE, "report_broad"),
])
def test_the_report_renders_every_plot_and_requests_nothing(imu, optical, name):
    browser = chromium()
    with tempfile.TemporaryDirectory() as d:
        report = os.path.join(d, "report.html")
        run = subprocess.run([CLI, "calibrate", "--imu", imu, "--optical", optical, "--report", report, "--quiet"],
                             capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        html = open(report, encoding="utf-8").read()
        # Self-contained: no script, no external resource of any kind.
        assert "<script" not in html.lower()
        assert not re.search(r"(src|href)\s*=", html, re.I)
        assert not re.search(r"https?://|url\(", html, re.I)
        for section in ("Figs. 2 and 3", "Residuals", "Clock offset", "Excitation", "Half-split consistency", "Warnings",
                        "Methods paragraph"):
            assert section in html, section
        assert "Podobnik" in html and "BROAD" in html and "imualign 0." in html

        # Every plot has geometry and something drawn in it.
        measured_copy = os.path.join(d, "measured.html")
        with open(measured_copy, "w", encoding="utf-8") as f:
            f.write(html.replace("</body>", MEASURE + "</body>"))
        dom = headless(browser, "--virtual-time-budget=10000", "--dump-dom", "file://" + measured_copy)
        m = re.search(r'<pre id="measured">(.*?)</pre>', dom.stdout, re.S)
        assert m, dom.stderr[-2000:]
        plots = json.loads(m.group(1).replace("&quot;", '"'))
        assert len(plots) == 11, [p["title"] for p in plots]  # 6 rates before and after, 3 zooms, residuals, correlation
        for p in plots:
            assert p["width"] > 100 and p["height"] > 100, p
            assert p["paths"] >= 1 and p["length"] > 200, p

        # No request leaves the file: Chromium's network log of the original report.
        netlog = os.path.join(d, "net.json")
        shot = os.path.join(d, "report.png")
        headless(browser, "--log-net-log=" + netlog, "--window-size=1200,4200", "--screenshot=" + shot,
                 "file://" + report)
        assert not page_requests(netlog), page_requests(netlog)
        assert os.path.getsize(shot) > 50000
        # The check can fail: the same report with one external image is caught.
        leaky = os.path.join(d, "leaky.html")
        with open(leaky, "w", encoding="utf-8") as f:
            f.write(html.replace("</body>", '<img src="http://192.0.2.1/x.png"></body>'))
        leaky_log = os.path.join(d, "leaky.json")
        headless(browser, "--log-net-log=" + leaky_log, "--virtual-time-budget=3000", "--dump-dom", "file://" + leaky)
        assert any("192.0.2.1" in u for u in page_requests(leaky_log))
        os.makedirs(ARTIFACTS, exist_ok=True)
        shutil.copy(shot, os.path.join(ARTIFACTS, name + ".png"))
