"""The web viewer: served offline by the service, and driven in a real headless browser.

The browser test needs Chromium (Debian's ``chromium`` package; Playwright comes with the test
dependencies); where there is none it is skipped, and says so.
``REACHPLAN_VIEWER_SCREENSHOT=path`` keeps its screenshot there (the README's is
``docs/viewer.png``).
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from core.model.robot import Robot
from service.schemas import KinematicsResponse
from tests.service.server import REPO, Server

STATIC = REPO / "service" / "static"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("viewer"), REACHPLAN_WORKERS="2") as s:
        yield s


def test_the_page_and_its_files_come_from_the_service(server: Server) -> None:
    page = server.client.get("/viewer")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    for name in ("viewer.js", "scenes.json"):
        assert server.client.get(f"/viewer/{name}").status_code == 200
    assert server.client.get("/viewer/../app.py").status_code == 404
    # Offline: nothing is fetched from another host.
    for path in STATIC.iterdir():
        assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:)?//", path.read_text()), path
        assert "cdn" not in path.read_text().lower(), path


def test_kinematics_places_every_geometry(server: Server, panda: Robot) -> None:
    X = np.array([panda.reference, panda.reference + 0.2])
    answer = KinematicsResponse.model_validate(server.client.post("/v1/kinematics", json={
        "configurations": X.tolist(), "geometry": True,
        "obstacles": [{"type": "box", "size": [0.1, 0.2, 0.3], "position": [0.5, 0, 0.2]}],
    }).json())
    n = panda.collision_model.ngeoms
    assert len(answer.geometries) == n and len(answer.placements[0]) == n
    assert np.allclose(answer.ee, panda.ee_positions(X), atol=1e-9)
    assert answer.robot_meshes is not None and len(answer.robot_meshes) == n
    assert all(len(m.triangles) > 0 for m in answer.robot_meshes)
    (box,) = answer.obstacle_meshes or []
    v = np.array(box.vertices)
    assert np.allclose(v.min(axis=0), [0.45, -0.1, 0.05]) and len(box.triangles) == 12
    # A placement is a position and a unit quaternion.
    p = np.array(answer.placements[1])
    assert np.allclose(np.linalg.norm(p[:, 3:], axis=1), 1.0)


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_the_page_plans_and_animates_in_a_browser(server: Server, tmp_path: Path) -> None:
    playwright = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed")
    executable = chromium()
    if executable is None:
        pytest.skip("no Chromium on this machine (Debian package chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable,
                                    args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": 1400, "height": 1050})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(server.url + "/viewer")
        page.wait_for_function("document.getElementById('status').textContent"
                               ".startsWith('ready')", timeout=60_000)
        page.click("#plan")
        page.wait_for_function("document.getElementById('status').textContent"
                               ".startsWith('planned')", timeout=120_000)
        page.wait_for_timeout(1500)  # let the animation run
        frame = page.evaluate("document.getElementById('slider').value")
        shot = Path(os.environ.get("REACHPLAN_VIEWER_SCREENSHOT", tmp_path / "viewer.png"))
        page.screenshot(path=str(shot), full_page=True)
        fractions = page.evaluate("""() => {
            const out = {};
            for (const id of ['view', 'plot-q', 'plot-qd', 'plot-qdd', 'plot-tau']) {
                const c = document.getElementById(id);
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let ink = 0, robot = 0;
                for (let i = 0; i < d.length; i += 4) {
                    if (d[i] < 235 || d[i + 1] < 235 || d[i + 2] < 235) ink++;
                    if (d[i] > 150 && d[i + 1] > 60 && d[i + 1] < 160 && d[i + 2] < 90) robot++;
                }
                out[id] = [ink / (d.length / 4), robot / (d.length / 4)];
            }
            return out;
        }""")
        # A row past a position limit is marked in red (#d00) on the position plot.
        red = page.evaluate("""() => {
            const count = () => {
                const c = document.getElementById('plot-q');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0;
                for (let i = 0; i < d.length; i += 4) {
                    if (d[i] > 210 && d[i] < 230 && d[i + 1] < 10 && d[i + 2] < 10) n++;
                }
                return n;
            };
            drawPlots(0);
            const before = count();
            const robot = state.robots[state.plan.robot];
            state.plan.table.q = state.plan.table.q.map((row, i) => i === 5
                ? row.map((v, j) => j === 0 ? robot.upper[0] + 0.2 : v) : row);
            drawPlots(0);
            return [before, count()];
        }""")
        # The goal's frame (its z axis blue, #0050ff) or its axis cone (purple, #8e24aa).
        goal_marks = page.evaluate("""() => {
            const count = (r, g, b) => {
                const c = document.getElementById('view');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0;
                for (let i = 0; i < d.length; i += 4) {
                    if (Math.abs(d[i] - r) < 12 && Math.abs(d[i + 1] - g) < 12
                        && Math.abs(d[i + 2] - b) < 12) n++;
                }
                return n;
            };
            const point = state.request.goal;
            const marks = () => [count(0, 80, 255), count(142, 36, 170)];
            draw();
            const plain = marks();
            state.request.goal = {...point, orientation: [0, 0, 0, 1]};
            draw();
            const frame = marks();
            state.request.goal = {...point, axis: {tool: [0, 0, 1], direction: [0, 0, -1],
                                                   angle_tolerance_rad: 0.3}};
            draw();
            const cone = marks();
            state.request.goal = point;
            return [plain, frame, cone];
        }""")
        # A scene with a control law: the simulated loop's tracking error is plotted.
        hidden = page.evaluate("getComputedStyle(document.getElementById('plot-err')).display")
        names = page.evaluate("state.scenes.map((s) => s.name)")
        page.select_option("#scene", str(next(i for i, n in enumerate(names) if "torque" in n)))
        page.click("#plan")
        page.wait_for_function("document.getElementById('status').textContent"
                               ".startsWith('planned')", timeout=120_000)
        tracking = page.evaluate("""() => {
            const c = document.getElementById('plot-err');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let ink = 0;
            for (let i = 0; i < d.length; i += 4) if (d[i] < 235 || d[i + 2] < 235) ink++;
            return [getComputedStyle(c).display, ink / (d.length / 4),
                    state.plan.control.simulated.q.length];
        }""")
        browser.close()
    assert not errors, errors
    assert hidden == "none"  # no control asked, no error plot
    assert tracking[0] != "none" and tracking[1] > 0.02 and tracking[2] > 10, tracking
    plain, axes, cone = goal_marks
    assert plain == [0, 0] and axes[0] > 8 and axes[1] == 0 and cone[1] > 50, goal_marks
    assert int(frame) > 0  # the animation advanced
    ink, robot = fractions["view"]
    assert ink > 0.05 and robot > 0.005, fractions  # scene drawn, the orange robot among it
    for plot in ("plot-q", "plot-qd", "plot-qdd", "plot-tau"):
        assert fractions[plot][0] > 0.02, (plot, fractions)
    assert shot.stat().st_size > 10_000
    assert red[0] == 0 and red[1] >= 9, red  # no row beyond before; one marker after


def test_the_page_asks_a_keyed_service_for_its_key(tmp_path: Path) -> None:
    """With API keys the page still loads; the API answers its first call 401, the page asks
    for the key, and with it the robots list comes and the page is ready."""
    playwright = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed")
    executable = chromium()
    if executable is None:
        pytest.skip("no Chromium on this machine (Debian package chromium)")
    key = "viewer-key-0123456789abcdef"
    with Server(tmp_path, REACHPLAN_WORKERS="1", REACHPLAN_API_KEYS=key) as keyed, \
            playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable,
                                    args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page()
        asked: list[str] = []

        def answer(dialog) -> None:
            asked.append(dialog.message)
            dialog.accept(key)

        page.on("dialog", answer)
        page.goto(keyed.url + "/viewer")
        page.wait_for_function("document.getElementById('status').textContent"
                               ".startsWith('ready')", timeout=60_000)
        robots = page.evaluate("Object.keys(state.robots)")
        browser.close()
    assert len(asked) == 1 and "API key" in asked[0]
    assert "panda" in robots
