"""The console at ``/`` in a real browser: Debian's Chromium, headless, driven by
Playwright (pytest-playwright's ``page`` fixture). The walk drawn and the cost shown
must equal the API's answer.

Skipped, saying why, when Chromium (``apt-get install -y chromium``) or Playwright
(``pip install -e '.[dev]'``) is absent. ``MUSTPASS_CONSOLE_PNG=docs/console.png``
makes the screenshot test write the README's picture there.
"""

from __future__ import annotations

import os
import shutil
import warnings
from pathlib import Path

import pytest

import mustpass

pytest.importorskip("playwright", reason="browser tests need Playwright: pip install -e '.[dev]'")
pytest.importorskip("pytest_playwright", reason="browser tests need pytest-playwright: pip install -e '.[dev]'")
httpx = pytest.importorskip("httpx", reason="the console tests need httpx: pip install -e .")

from mustpass.service import create_app, serve_in_thread  # noqa: E402

CHROMIUM = os.environ.get("MUSTPASS_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None, reason="Chromium not found (apt-get install -y chromium, or set "
                                                "MUSTPASS_CHROMIUM to its path)"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning"),
]

M = ["3", "5", "9"]


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args):
    """pytest-playwright launches Debian's Chromium, headless (no downloaded browser)."""
    return {**browser_type_launch_args, "executable_path": CHROMIUM, "headless": True,
            "args": ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"]}


@pytest.fixture(scope="session")
def browser_context_args(browser_context_args):
    return {**browser_context_args, "viewport": {"width": 1280, "height": 900}}


@pytest.fixture(scope="module")
def server():
    graphs = {"exploration": mustpass.scenario("exploration"), "maneuver": mustpass.scenario("maneuver")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        app = create_app(graphs)
    with serve_in_thread(app) as url:
        yield url


@pytest.fixture()
def console(page, server):
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.set_default_timeout(20_000)
    page.goto(server + "/?graph=exploration")
    page.wait_for_selector('[data-node="21"]')
    yield page
    assert errors == []


def idle(page) -> None:
    page.wait_for_selector("body[data-state=idle]")


def shown(page) -> dict:
    """What the page shows: status, cost, path, the walk it drew, the mission id."""
    idle(page)
    walk = page.locator("[data-testid=walk]")
    return {
        "status": page.inner_text("[data-testid=status]"),
        "cost": page.inner_text("[data-testid=cost]"),
        "path": page.inner_text("[data-testid=path]"),
        "drawn": walk.get_attribute("data-path"),
        "segments": (walk.get_attribute("d") or "").count("L"),
        "mission": page.get_attribute("[data-testid=mission]", "data-id"),
        "replans": page.locator("[data-testid=replans] li").count(),
    }


def api_solve(server: str, **body) -> dict:
    r = httpx.post(server + "/solve", json={"graph": "exploration", **body}, timeout=30)
    r.raise_for_status()
    return r.json()


def assert_shows(got: dict, plan: dict) -> None:
    """The page shows ``plan`` (an API answer): cost (the number only), status, path, and the
    drawn walk passes the same nodes."""
    assert got["status"] == plan["status"]
    assert float(got["cost"]) == plan["cost"]
    assert got["path"] == ",".join(plan["path"]) == got["drawn"]
    assert got["segments"] == len(plan["path"]) - 1


def plan_by_typing(page, start: str, end: str, mandatory: list[str]) -> dict:
    page.fill("[data-testid=start]", start)
    page.fill("[data-testid=end]", end)
    page.fill("[data-testid=mandatory]", ",".join(mandatory))
    page.click("[data-testid=plan]")
    page.wait_for_function("document.querySelector('[data-testid=status]').textContent !== '-'")
    return shown(page)


def test_plan_by_typing_ids(console, server):
    got = plan_by_typing(console, "0", "21", M)
    assert_shows(got, api_solve(server, start="0", end="21", mandatory=M))
    assert console.inner_text("[data-testid=order]").split(" \u2192 ") == api_solve(
        server, start="0", end="21", mandatory=M)["mandatory_order"]
    assert console.inner_text("[data-testid=gap]") == "0.00 %"
    assert console.inner_text("[data-testid=time]").endswith(" ms")


def test_plan_by_clicking_nodes(console, server):
    console.check("[data-testid=mode-start]")
    console.click('[data-node="7"]')
    console.check("[data-testid=mode-end]")
    console.click('[data-node="19"]')
    console.check("[data-testid=mode-waypoint]")
    for v in ("12", "16", "1", "16"):  # the second click on 16 takes it off again
        console.click(f'[data-node="{v}"]')
    assert console.input_value("[data-testid=start]") == "7"
    assert console.input_value("[data-testid=end]") == "19"
    assert console.input_value("[data-testid=mandatory]") == "12,1"
    assert "start" in console.get_attribute('[data-node="7"]', "class")
    assert "waypoint" in console.get_attribute('[data-node="12"]', "class")
    console.click("[data-testid=plan]")
    console.wait_for_function("document.querySelector('[data-testid=status]').textContent !== '-'")
    assert_shows(shown(console), api_solve(server, start="7", end="19", mandatory=["12", "1"]))


def test_block_an_edge_of_the_walk_and_replan(console, server):
    before = plan_by_typing(console, "0", "21", M)
    path = before["path"].split(",")
    u, v = path[3], path[4]
    key = "|".join(sorted((u, v)))
    console.click(f'[data-edge="{key}"]')
    console.wait_for_function("document.querySelectorAll('[data-testid=replans] li').length === 2")
    after = shown(console)
    mission = httpx.get(f"{server}/missions/{after['mission']}", timeout=30).json()
    assert mission["blocked"] in ([[u, v]], [[v, u]])
    assert_shows(after, mission["plan"])
    G = mustpass.scenario("exploration")
    G.remove_edge(u, v)
    assert mission["plan"]["cost"] == mustpass.solve(G, "0", "21", M).cost
    assert (u, v) not in zip(mission["plan"]["path"], mission["plan"]["path"][1:])
    assert "blocked" in console.get_attribute(f'[data-edge="{key}"]', "class")
    assert "block" in console.locator("[data-testid=replans] li").nth(1).inner_text()
    # click it again: unblocked, back to the first plan's cost
    console.click(f'[data-edge="{key}"]')
    console.wait_for_function("document.querySelectorAll('[data-testid=replans] li').length === 3")
    again = shown(console)
    assert float(again["cost"]) == float(before["cost"])
    assert "blocked" not in console.get_attribute(f'[data-edge="{key}"]', "class")


def test_edges_blocked_before_planning_and_advance(console, server):
    console.click('[data-edge="0|3"]')  # no mission yet: marked, sent with the plan
    got = plan_by_typing(console, "0", "21", M)
    mission = httpx.get(f"{server}/missions/{got['mission']}", timeout=30).json()
    assert mission["blocked"] in ([["0", "3"]], [["3", "0"]])
    assert_shows(got, mission["plan"])
    path = got["path"].split(",")
    console.fill("[data-testid=advance-at]", "2")
    console.click("[data-testid=advance]")
    console.wait_for_function("document.querySelectorAll('[data-testid=replans] li').length === 2")
    moved = shown(console)
    assert moved["path"].split(",")[0] == path[2]
    assert_shows(moved, httpx.get(f"{server}/missions/{got['mission']}", timeout=30).json()["plan"])


def test_graph_select_and_errors(console):
    console.select_option("[data-testid=graph-select]", "maneuver")
    console.wait_for_selector('[data-node="14"]')
    idle(console)
    assert console.locator("[data-node]").count() == 15
    console.fill("[data-testid=start]", "0")
    console.fill("[data-testid=mandatory]", "3,nowhere")
    console.click("[data-testid=plan]")
    console.wait_for_function("document.querySelector('[data-testid=error]').textContent !== ''")
    assert "'nowhere' is not in graph 'maneuver'" in console.inner_text("[data-testid=error]")
    assert console.inner_text("[data-testid=status]") == "-"


def test_token(page):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        app = create_app({"maneuver": mustpass.scenario("maneuver")}, token="t0ken", warm=False)
    with serve_in_thread(app) as url:
        page.goto(url + "/")
        page.wait_for_function("document.querySelector('[data-testid=error]').textContent.includes('token')")
        page.fill("[data-testid=token]", "t0ken")
        page.press("[data-testid=token]", "Enter")
        page.dispatch_event("[data-testid=token]", "change")
        page.wait_for_selector('[data-node="14"]')
        got = plan_by_typing(page, "0", "14", ["3"])
        assert got["status"] == "optimal"


def test_screenshot(console, tmp_path):
    plan_by_typing(console, "0", "21", M)
    path = shown(console)["path"].split(",")
    console.click(f'[data-edge="{"|".join(sorted(path[3:5]))}"]')
    console.wait_for_function("document.querySelectorAll('[data-testid=replans] li').length === 2")
    idle(console)
    out = Path(os.environ.get("MUSTPASS_CONSOLE_PNG") or tmp_path / "console.png")
    console.screenshot(path=str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_mission_with_windows_shows_the_schedule(console, server):
    """Constraints typed in the console reach the service; the schedule table shows each
    waypoint's arrival beside its window, as the API answers."""
    console.click("[data-testid=constraints] summary")
    console.fill("[data-testid=windows]", "3:0-400, 9:100-2000")
    console.fill("[data-testid=service]", "5:10")
    got = plan_by_typing(console, "0", "21", M)
    plan = api_solve(server, start="0", end="21", mandatory=M, time_windows={"3": [0, 400], "9": [100, 2000]},
                     service_time={"5": 10})
    assert_shows(got, plan)
    rows = console.locator("[data-testid=schedule] tbody tr")
    assert rows.count() == len(plan["schedule"])
    for i, entry in enumerate(plan["schedule"]):
        cells = rows.nth(i).locator("td").all_inner_texts()
        assert cells[0] == entry["node"] and float(cells[2]) == entry["arrival"]
        assert cells[3] == {"3": "[0, 400]", "9": "[100, 2000]"}.get(entry["node"], "-")
    assert console.inner_text("[data-testid=objective-value]") == f"{plan['objective']} (cost)"


def test_open_end_with_optional_rewards(console, server):
    console.click("[data-testid=constraints] summary")
    console.fill("[data-testid=optional]", "9:100, 17:5")
    console.select_option("[data-testid=objective]", "reward")
    console.fill("[data-testid=budget]", "3000")
    got = plan_by_typing(console, "0", "any", ["3"])
    plan = api_solve(server, start="0", open_end=True, mandatory=["3"], optional={"9": 100, "17": 5},
                     objective="reward", budget=3000)
    assert_shows(got, plan)
    served = [v for v in plan["served"] if v in ("9", "17")]
    assert console.inner_text("[data-testid=optional-served]").startswith(", ".join(served))
