"""``ilkit report``: the run and bench pages hold what they promise, reference nothing outside themselves, and
render in headless Chromium with no console error and every image loaded."""

import base64
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ilkit.errors import IlkitError
from ilkit.eval.report_html import write_report

CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")


@pytest.fixture(scope="module")
def run_page(tmp_path_factory) -> Path:
    """A tiny run (3 fork demos, 10 training steps: its policy fails) and its page: 3 episodes, 1 + 2 GIFs."""
    import ilkit

    root = tmp_path_factory.mktemp("report")
    ilkit.collect.collect("fork", root / "demos", 3, seed=0, num_envs=1)
    ilkit.train(root / "demos", root / "run", policy="mse", steps=10, batch_size=16, log_every=2, progress=False)
    return write_report(root / "run", episodes=3, seed=1000, videos=1, failed_videos=2)


@pytest.fixture(scope="module")
def bench_page(tmp_path_factory) -> Path:
    import matplotlib.pyplot as plt

    root = tmp_path_factory.mktemp("bench")
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [1, 0])
    fig.savefig(root / "fig.png")
    plt.close(fig)
    rows = [{"policy": "expert", "success_rate": 1.0, "head_kwargs": None},
            {"policy": "mdn", "success_rate": 0.9, "head_kwargs": {"components": 5}}]
    (root / "results.json").write_text(json.dumps({"bench": "multimodal", "config": {"steps": 3}, "rows": rows,
                                                   "targets": [{"target": "mdn >= 0.95", "pass": False}],
                                                   "figures": {"histograms": "fig.png", "rollouts": "gone.png"}}))
    return write_report(root / "results.json")


def images(text: str) -> list[tuple[str, bytes]]:
    """(mime, bytes) of every inlined image, in page order."""
    return [(m, base64.b64decode(b)) for m, b in re.findall(r'<img src="data:([a-z/+]+);base64,([A-Za-z0-9+/=]+)"', text)]


def test_the_run_page_has_every_section_and_inlines_everything(run_page):
    assert run_page.name == "report.html" and run_page.parent.name == "run"
    text = run_page.read_text()
    for heading in ("Config", "Learning curves", "Dataset", "Evaluation", "Rollouts", "Action distribution", "Failed seeds"):
        assert f"<h2>{heading}</h2>" in text
    assert "policy:mse" in text and "expert:scripted" in text, "the policy and the expert on the same seeds"
    assert re.search(r"3 of 3 episodes failed: seeds 1000, 1001, 1002", text), "10 training steps do not make a driver"
    pics = images(text)
    gifs = [b for m, b in pics if m == "image/gif"]
    assert len(gifs) == 3 and all(b.startswith(b"GIF89a") for b in gifs), "1 rollout + 2 failed seeds"
    assert [m for m, _ in pics].count("image/png") == 2, "learning curves and action distribution"
    import imageio.v3 as iio

    assert iio.imread(gifs[0], index=None).shape[0] > 10, "an animation, not a still"
    assert not re.search(r'(src|href)="(?!data:)', text) and "<script" not in text and "<link" not in text


def test_the_bench_page_shows_rows_targets_chart_and_named_figures(bench_page):
    assert bench_page.name == "results.html"
    text = bench_page.read_text()
    assert "<h2>Results</h2>" in text and "<h2>Targets</h2>" in text and "<h2>Success rate</h2>" in text
    assert "mdn &gt;= 0.95" in text and "{&quot;components&quot;: 5}" in text, "escaped cells, nested values as JSON"
    assert "rollouts: gone.png not found" in text, "a missing figure is said, not dropped"
    pngs = [b for m, b in images(text) if m == "image/png"]
    assert len(pngs) == 2 and (bench_page.parent / "fig.png").read_bytes() in pngs, "the chart and the named figure"


def test_bad_paths_and_inputs_are_one_line(tmp_path):
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "bad.json").write_text(json.dumps({"rows": 3}))
    (tmp_path / "empty").mkdir()
    (tmp_path / "text.json").write_text("progress\nmore progress\n")
    for path, out, message in ((tmp_path / "notes.txt", None, "give a run directory"),
                               (tmp_path / "nothing", None, "no such file or directory"),
                               (tmp_path / "bad.json", None, "'rows' must be a list of objects"),
                               (tmp_path / "text.json", None, "not a JSON object (nor --json output"),
                               (tmp_path / "bad.json", tmp_path / "r.txt", "use a .html path"),
                               (tmp_path / "empty", None, "missing config.json")):
        with pytest.raises(IlkitError, match=re.escape(message)) as e:
            write_report(path, out)
        assert "\n" not in str(e.value)


def test_printed_json_output_is_read_from_its_last_line(tmp_path):
    """``ilkit bench ... --json > out.json`` may hold progress lines before the object (the --json convention)."""
    (tmp_path / "out.json").write_text("[bench] row 1 ...\n" + json.dumps({"bench": "x", "rows": [{"policy": "p9", "success_rate": 0.5}]}) + "\n")
    assert "<td>p9</td>" in write_report(tmp_path / "out.json").read_text()


def test_the_cli_writes_the_page_where_asked(bench_page, tmp_path):
    out = tmp_path / "page.html"
    proc = subprocess.run([sys.executable, "-m", "ilkit.cli", "report", str(bench_page.with_suffix(".json")), "--out", str(out), "--json"],
                          capture_output=True, text=True, check=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    obj = json.loads(proc.stdout.strip().splitlines()[-1])
    assert obj["report"] == str(out) and obj["bytes"] == out.stat().st_size > 0


@pytest.fixture(scope="module")
def browser():
    if not (CHROMIUM.is_file() and CHROMEDRIVER.is_file()):
        pytest.skip(f"headless Chromium check needs {CHROMIUM} and {CHROMEDRIVER}")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)  # explicit paths: selenium-manager never downloads anything
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)
    yield driver
    driver.quit()


LOADED = """
const imgs = [...document.images], videos = [...document.querySelectorAll('video')];
return {images: imgs.length, broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt),
        videos: videos.length, unready: videos.filter(v => v.readyState < 2).length};
"""


@pytest.mark.parametrize("which", ["run_page", "bench_page"])
def test_the_page_renders_in_headless_chromium(which, browser, request):
    path = request.getfixturevalue(which)
    browser.get(path.resolve().as_uri())
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(browser, 20).until(lambda d: d.execute_script("return document.readyState") == "complete")
    state = browser.execute_script(LOADED)
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert not errors, errors
    assert state["images"] == (5 if which == "run_page" else 2) and state["broken"] == [], state
    assert state["unready"] == 0, state


def test_a_broken_image_is_caught_by_the_browser_check(browser, tmp_path):
    """The check above can fail: a page with a corrupt inlined image reports it."""
    page = tmp_path / "broken.html"
    page.write_text('<!DOCTYPE html><html><body><img alt="bad" src="data:image/png;base64,AAAA"></body></html>')
    browser.get(page.as_uri())
    assert browser.execute_script(LOADED)["broken"] == ["bad"]

