"""The replay page: its data against the runs and the core, bad input, and the page itself in headless Chromium."""
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.execution import RunConfig, simulate
from orchestrator.observer import Recorder
from orchestrator.results import read_csv, write_csv
from orchestrator.ssp import read_system
from truckapp import AppError
from truckapp.systems import SSP_MODELS
from truckapp.view import COLUMNS, read_runs, scene_of, view_data, write_view
from truckassist.tracks import resolve_track
from truckassist.vehicle import point_ahead

pytestmark = pytest.mark.fmu
ARTIFACTS = Path(__file__).resolve().parents[2] / "build" / "test-artifacts"


@pytest.fixture(scope="module")
def two_runs(built_fmus, tmp_path_factory):
    """The main job's two runs over 20 s, as CSV files."""
    folder = tmp_path_factory.mktemp("runs")
    paths = []
    for name in ("day_unassisted", "day_assisted"):
        recorder = Recorder()
        simulate(read_system(SSP_MODELS / f"{name}.ssd"), RunConfig(stop_time=20.0), [recorder])
        paths.append(write_csv(folder / f"{name}.csv", recorder.result))
    return paths


@pytest.fixture(scope="module")
def page_file(two_runs):
    return write_view(read_runs(two_runs), scene_of(), two_runs[0].with_name("view.html"))


def embedded(page_file):
    text = page_file.read_text(encoding="utf-8")
    return json.loads(re.search(r"const DATA = (\{.*?\});\n", text, re.S).group(1))


def test_the_page_carries_both_runs_as_recorded(two_runs, page_file):
    data = embedded(page_file)
    assert [r["name"] for r in data["runs"]] == ["day_unassisted", "day_assisted"]
    for run, path in zip(data["runs"], two_runs):
        result = read_csv(path)
        for key, column in COLUMNS.items():
            np.testing.assert_allclose(run[key], result[column].astype(float), rtol=0, atol=5e-5, err_msg=key)


def test_the_visible_road_starts_at_the_eyes_closest_point(two_runs, page_file):
    # independent of the walk the page's data use: the closest point searched over the whole road
    road, scene = resolve_track("day"), scene_of()
    run, result = embedded(page_file)["runs"][1], read_csv(two_runs[1])
    for k in (0, 333, 999):
        eye = point_ahead(*(float(result[COLUMNS[c]][k]) for c in ("x_rear", "y_rear", "theta")), scene.eye_offset)
        assert run["s_eye"][k] == pytest.approx(road.closest_point(*eye).s, abs=1e-3)
    assert embedded(page_file)["scene"]["visibility"] == 150.0


def test_the_page_loads_nothing_from_the_network(page_file):
    text = page_file.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)
    assert "fetch(" not in text and "import(" not in text


def test_a_result_without_a_column_the_page_needs_names_file_and_column(two_runs, tmp_path):
    result = read_csv(two_runs[0])
    write_csv(tmp_path / "cut.csv", result, columns=[n for n in result.dtype.names if n != "Inattention.i_p"])
    with pytest.raises(AppError, match=r"cut\.csv: no column 'Inattention.i_p'"):
        read_runs([tmp_path / "cut.csv"])


def test_a_run_on_another_road_than_the_one_named_is_refused(two_runs):
    with pytest.raises(AppError, match=r"run 'day_unassisted': its desired path .* leaves track 'night' by .* m: give the track"):
        view_data(read_runs(two_runs[:1]), scene_of("night"))


def test_the_cli_writes_the_page_and_refuses_three_runs(two_runs, tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "truckapp.cli", "view", *map(str, args)], capture_output=True,
                              text=True)
    done = cli(*two_runs, "--out", tmp_path / "v.html")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "v.html").stat().st_size > 100_000
    refused = cli(*two_runs, two_runs[0])
    assert refused.returncode == 2 and refused.stderr.strip().count("\n") == 0 and "Traceback" not in refused.stderr


@pytest.mark.parametrize("text, message", [
    (None, "run.csv: No such file or directory"),
    ("time,x\n0,1\n0.02\n", "run.csv, line 3: 1 values for 2 columns"),
])
def test_a_result_file_the_cli_cannot_read_is_one_line_and_exit_2(tmp_path, text, message):
    if text is not None:
        (tmp_path / "run.csv").write_text(text)
    refused = subprocess.run([sys.executable, "-m", "truckapp.cli", "view", str(tmp_path / "run.csv")],
                             capture_output=True, text=True)
    assert (refused.returncode, refused.stderr) == (2, f"orchestrator: error: {tmp_path / message}\n")


# ---- in a real browser ----

@pytest.fixture(scope="module")
def browser(chromium):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu",
                                                                    "--disable-background-networking"])
        yield browser
        browser.close()


@pytest.fixture
def page(browser, page_file):
    page = browser.new_page(viewport={"width": 1360, "height": 1000})
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.route(re.compile(r"^(?!file:).*"), lambda route: (errors.append(route.request.url), route.abort()))
    page.goto(page_file.as_uri())
    page.wait_for_function("window.replay && window.replay.ready", timeout=10_000)
    yield page
    assert errors == []   # no script error, no request beyond the file
    page.close()


@pytest.mark.browser
@pytest.mark.parametrize("t", [0.0, 3.3, 10.01, 19.99, 20.0])
def test_the_drawn_trucks_are_where_the_runs_put_them(page, two_runs, t):
    drawn = page.evaluate(f"window.replay.setTime({t})")
    assert [d["name"] for d in drawn] == ["day_unassisted", "day_assisted"]
    for d, path in zip(drawn, two_runs):
        result = read_csv(path)
        k = int(np.searchsorted(result["time"], t + 1e-9, side="right")) - 1   # the last sample at or before t
        assert d["k"] == k and d["t"] == pytest.approx(result["time"][k])
        for key in ("x_rear", "y_rear", "theta"):
            assert d[key] == pytest.approx(result[COLUMNS[key]][k], abs=1e-4), key


@pytest.mark.browser
def test_the_truck_is_painted_where_the_page_says(page):
    from matplotlib.image import imread

    page.evaluate("window.replay.setTime(12.5)")
    for i, drawn in enumerate(page.evaluate("window.replay.drawn")):
        pixels = imread(io.BytesIO(page.locator(f"#view{i}").screenshot()), format="png")
        probe = pixels[int(round(drawn["probe"]["y"])), int(round(drawn["probe"]["x"]))][:3]
        truck = np.array([int(drawn["truckColour"][j:j + 2], 16) / 255 for j in (1, 3, 5)])
        np.testing.assert_allclose(probe, truck, atol=0.02)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "view.png"), full_page=True)


@pytest.mark.browser
def test_scrubbing_a_plot_and_playing_move_the_time(page):
    plot = page.locator("#plots canvas").first
    box = plot.bounding_box()
    # the plots' time axis starts 46 px in (of 640) and ends 10 px before their right edge
    x = box["x"] + (46 + 0.5 * (640 - 56)) * box["width"] / 640
    page.mouse.click(x, box["y"] + box["height"] / 2)
    assert page.evaluate("window.replay.time") == pytest.approx(10.0, abs=0.1)
    page.evaluate("window.replay.setTime(0); document.getElementById('speed').value = '10'")
    page.click("#play")
    page.wait_for_function("window.replay.time > 2", timeout=5_000)
    page.click("#play")
    paused = page.evaluate("window.replay.time")
    page.wait_for_timeout(200)
    assert page.evaluate("window.replay.time") == paused
