"""The HTML report renders in headless Chromium with every figure and table present."""

import re
import shutil
import subprocess

import matplotlib.pyplot as plt
import pytest

from lpvctrl.cases.common import CaseResult, Comparison
from lpvctrl.report import build_markdown, build_report


def _fake_run(out):
    for name in ("alpha", "beta"):
        d = out / name
        d.mkdir(parents=True)
        fig, ax = plt.subplots(figsize=(3, 2))
        ax.plot([0, 1], [1, 0])
        fig.savefig(d / "fig1.png")
        plt.close(fig)
        r = CaseResult(name, f"case {name}", [
            Comparison("gamma", 0.5, 0.501, 0.005), Comparison("steps", 7, 9, kind="info")],
            metrics={"x": 1.0}, assumptions=["we chose A"], figures=["fig1.png"],
            timings={"step_s": 1e-5})
        r.write(d)


def test_report_content(tmp_path):
    _fake_run(tmp_path)
    p = build_report(tmp_path)
    html = p.read_text()
    assert html.count('<table class="comparison">') == 2
    assert html.count("data:image/png;base64,") == 2
    assert "we chose A" in html and "thesis value" in html


def test_missing_case_is_flagged(tmp_path):
    _fake_run(tmp_path)
    html = build_report(tmp_path, ["alpha", "gamma"]).read_text()
    assert "did not complete" in html


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(_chromium() is None, reason="chromium not installed (make browser-deps)")
def test_report_renders_in_headless_chromium(tmp_path):
    _fake_run(tmp_path)
    p = build_report(tmp_path)
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=5000"]
    dom = subprocess.run([_chromium(), *flags, "--dump-dom", p.as_uri()], capture_output=True,
                         text=True, timeout=120).stdout
    m = re.search(r"figures loaded: (\d+) of (\d+)", dom)
    assert m, dom[-2000:]
    assert m.group(1) == m.group(2) == "2"
    assert dom.count('class="comparison"') == 2
    shot = tmp_path / "shot.png"
    subprocess.run([_chromium(), *flags, "--window-size=1200,1600", f"--screenshot={shot}",
                    p.as_uri()], capture_output=True, timeout=120)
    assert shot.exists() and shot.stat().st_size > 10_000


def test_figure_outside_case_folder_is_not_embedded(tmp_path):
    _fake_run(tmp_path)
    (tmp_path / "secret.txt").write_text("secret")
    s = (tmp_path / "alpha" / "summary.json")
    import json

    d = json.loads(s.read_text())
    d["figures"] = ["../secret.txt", "<b>x</b>.png"]
    s.write_text(json.dumps(d))
    html = build_report(tmp_path).read_text()
    assert "outside the case folder" in html and "c2VjcmV0" not in html  # base64("secret")
    assert "<b>x</b>" not in html and "&lt;b&gt;x&lt;/b&gt;" in html


def test_comparison_with_missing_value_is_not_ok():
    assert Comparison("g", 1.0, None, 0.1).ok is False
    assert Comparison("g", 1.0, float("nan"), 0.1).ok is False


def test_markdown_table(tmp_path):
    _fake_run(tmp_path)
    md = build_markdown(tmp_path).read_text()
    assert md.count("| quantity | thesis | ours |") == 2
    assert "| gamma | 0.5 | 0.501 | yes |" in md and "| steps | 7 | 9 | reported |" in md
