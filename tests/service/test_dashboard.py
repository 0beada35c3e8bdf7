"""The dashboard at ``/`` in headless Chromium, against a real server.

Debian's ``chromium`` (``/usr/bin/chromium``), driven by Playwright for Python; nothing is
downloaded (no ``playwright install``). Without that browser the tests skip, saying so,
except under CI (the environment variable ``CI`` set), where they fail: a skipped test must
not pass for a checked one.

The server is the module's real ``kb-expect serve`` (the ``server`` fixture of
``tests/service/conftest.py``); the tests make their scenes through its API, as a robot
would. Each test starts a fresh browser context (so a fresh tab's ``sessionStorage``), saves
screenshots into its ``tmp_path`` and fails on any uncaught error of the page.
"""

from __future__ import annotations

import copy
import os
import re
import time
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import httpx
import pytest
import yaml

from kb_expect.io.bundled import resolve_world

sync_api = pytest.importorskip("playwright.sync_api")

CHROMIUM = Path("/usr/bin/chromium")
FORK_ON_FLOOR: dict[str, Any] = {"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.0]}}}
"""An event that violates the breakfast's expectations: the fork on the kitchen floor."""
HOSTILE_ID = "<img/src/onerror=window.__xss=1>"
"""An entity id that is an ``<img>`` with an ``onerror`` handler if parsed as HTML (ids
have no whitespace, so ``/`` separates the attributes)."""
WAIT_MS = 20_000
"""How long to wait for the page to show something (the first check of a scene with every
source takes a few seconds on a loaded machine)."""


def _require_chromium() -> None:
    if CHROMIUM.exists():
        return
    message = f"Debian's chromium is not installed ({CHROMIUM} missing)"
    if os.environ.get("CI"):
        pytest.fail(message + "; under CI, a missing browser fails", pytrace=False)
    pytest.skip(message)


@pytest.fixture(scope="module")
def service(server: Any, token: str) -> SimpleNamespace:
    """The real ``kb-expect serve`` of tests/service/conftest.py: its page's URL, its token."""
    return SimpleNamespace(url=server.url.rstrip("/") + "/", token=token)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """One headless Chromium for the module's tests."""
    _require_chromium()
    with sync_api.sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True,
                                              args=["--no-sandbox"])
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    """A page in a fresh context; the test fails on any uncaught error of the page."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    tab = context.new_page()
    errors: list[str] = []
    tab.on("pageerror", lambda exc: errors.append(str(exc)))
    tab.set_default_timeout(WAIT_MS)
    yield tab
    context.close()
    assert errors == [], f"the page raised: {errors}"


@pytest.fixture
def api(service: Any) -> Iterator[httpx.Client]:
    """An HTTP client on the server with its token (what a robot would post through)."""
    with httpx.Client(base_url=service.url, timeout=60.0,
                      headers={"Authorization": f"Bearer {service.token}"}) as client:
        yield client


def _breakfast() -> dict[str, Any]:
    with open(resolve_world("breakfast"), encoding="utf-8") as stream:
        world: dict[str, Any] = yaml.safe_load(stream)
    return world


def _create(api: httpx.Client, world: dict[str, Any], scene_id: str) -> str:
    answer = api.post("/scenes", json={"world": world, "id": scene_id})
    assert answer.status_code == 201, answer.text
    made: str = answer.json()["id"]
    return made


def _enter_token(page: Any, token: str) -> None:
    page.locator("#gate").wait_for(state="visible")
    page.fill("#token", token)
    page.click("#token-submit")


def _leaves(node: dict[str, Any]) -> Iterator[dict[str, Any]]:
    if node["kind"] == "expectation":
        yield node
    for child in node.get("children", []):
        yield from _leaves(child)


def wait_until(page: Any, expression: str, timeout_ms: int = WAIT_MS) -> None:
    """Poll ``expression`` in the page until it is true. (Playwright's ``wait_for_function``
    evaluates a string with ``eval`` inside the page, which the page's Content-Security-Policy
    refuses now and then: ``EvalError ... 'unsafe-eval'``; ``page.evaluate`` is not subject
    to it.)"""
    deadline = time.monotonic() + timeout_ms / 1000
    while not page.evaluate(expression):
        assert time.monotonic() < deadline, f"the page never made {expression!r} true"
        page.wait_for_timeout(50)


def _rgb(css: str) -> tuple[int, ...]:
    return tuple(int(v) for v in re.findall(r"\d+", css)[:3])


def test_token_tree_and_a_live_violation(service: Any, api: httpx.Client, page: Any,
                                         tmp_path: Path) -> None:
    scene = _create(api, _breakfast(), "breakfast-live")
    page.goto(service.url)
    _enter_token(page, service.token)
    page.locator("#gate").wait_for(state="hidden")

    # the scenes, and the one chosen (the only one, or the first)
    page.locator(f'.scene-item[data-scene-id="{scene}"]').click()
    page.locator("#scene-title").filter(has_text=scene).wait_for()
    page.locator("#tree details.category").first.wait_for()
    assert page.locator("#tree summary .node-name").first.text_content() == "situation"
    assert page.locator("#violations li").count() == 0
    plotted = int(page.locator("#plot").get_attribute("data-points") or "0")
    line = page.locator("#plot .normality-line").get_attribute("d") if plotted else None
    page.screenshot(path=str(tmp_path / "1-before.png"), full_page=True)

    # unknown is shown as unknown ("?", grey), never as 0
    before = api.get(f"/scenes/{scene}/check").json()
    unknown = [leaf for leaf in _leaves(before["tree"]) if leaf["normality"] is None]
    assert unknown, "the breakfast with every source has expectations not ready at t = 0"
    page.click("#expand-all")
    for leaf in unknown[:3]:
        shown = page.locator(f'#tree .leaf[data-id="{leaf["id"]}"] .badge')
        assert shown.text_content() == "?"
        assert "unknown" in (shown.get_attribute("class") or "")
    page.evaluate("window.__sameDocument = true")

    # an event that violates expectations: the violation and the plot change, no reload
    answer = api.post(f"/scenes/{scene}/events", json=FORK_ON_FLOOR)
    assert answer.status_code == 200, answer.text
    violation = page.locator('#violations li[data-id="geometry:not_on_floor(fork_1)"]')
    violation.wait_for()
    assert violation.locator(".chip.source").text_content() == "geometry"
    assert violation.locator(".statement").text_content() == "fork_1 is not on the floor"
    assert "lowest point" in (violation.locator(".evidence").text_content() or "")
    assert violation.locator(".badge").text_content() == "0.00"
    wait_until(page, f"document.getElementById('plot').dataset.points > {plotted}")
    assert page.locator("#plot .normality-line").get_attribute("d") != line
    assert page.evaluate("window.__sameDocument") is True

    # worst first, as the service ranks them, with the sources of each
    after = api.get(f"/scenes/{scene}/check").json()
    shown_ids = page.locator("#violations li").evaluate_all("items => items.map(i => i.dataset.id)")
    assert shown_ids == [v["id"] for v in after["violations"]]
    assert page.locator("#violation-count").text_content() == str(len(after["violations"]))
    # the tree is coloured by normality: the violated leaf red, a met one green
    red = _rgb(page.locator('#tree .leaf[data-id="geometry:not_on_floor(fork_1)"] .badge')
               .evaluate("b => getComputedStyle(b).backgroundColor"))
    green = _rgb(page.locator('#tree .leaf[data-id="geometry:not_on_floor(plate_1)"] .badge')
                 .evaluate("b => getComputedStyle(b).backgroundColor"))
    assert red[0] > red[1] and green[1] > green[0], (red, green)
    sources = page.locator("#tree details.category > summary .chips").first.text_content()
    for source in after["tree"]["sources"]:
        assert source in (sources or "")
    # the plot drew the drop; its alerts are those of the stream's snapshots
    history = api.get(f"/scenes/{scene}/history").json()
    lines = history if isinstance(history, list) else history.get("lines", [])
    alerts = {(a["t"], a["node"], a["state"]) for line in lines for a in line.get("alerts", [])}
    assert page.locator("#plot").get_attribute("data-alerts") == str(len(alerts))
    assert page.locator("#plot .alert").count() == len(alerts)
    big = page.locator("#scene-normality").text_content()
    assert big == f"{int(after['normality'] * 100) / 100:.2f}"
    page.screenshot(path=str(tmp_path / "2-after.png"), full_page=True)

    # the token is kept for the tab: a reload does not ask again
    page.reload()
    page.locator("#tree details.category").first.wait_for()
    assert page.locator("#gate").is_hidden()


def test_a_wrong_token_is_asked_again(service: Any, api: httpx.Client, page: Any,
                                      tmp_path: Path) -> None:
    _create(api, _breakfast(), "breakfast-token")
    page.goto(service.url)
    _enter_token(page, "not-the-token")
    error = page.locator("#token-error")
    error.wait_for(state="visible")
    assert "401" in (error.text_content() or "")
    assert page.locator("#gate").is_visible()
    assert page.locator(".scene-item").count() == 0
    page.screenshot(path=str(tmp_path / "wrong-token.png"))
    assert page.evaluate("sessionStorage.getItem('kb-expect.token')") is None

    page.fill("#token", service.token)
    page.click("#token-submit")
    page.locator('.scene-item[data-scene-id="breakfast-token"]').wait_for()
    assert page.locator("#gate").is_hidden()


def test_request_data_is_shown_as_text(service: Any, api: httpx.Client, page: Any,
                                       tmp_path: Path) -> None:
    # the payload would make an element if it were parsed as HTML
    world = copy.deepcopy(_breakfast())
    fork = next(e for e in world["entities"] if e["id"] == "fork_1")
    fork["id"] = HOSTILE_ID
    scene = _create(api, world, "breakfast-hostile")
    event = copy.deepcopy(FORK_ON_FLOOR)
    event["pose"] = {HOSTILE_ID: event["pose"]["fork_1"]}
    assert api.post(f"/scenes/{scene}/events", json=event).status_code == 200

    page.goto(service.url)
    _enter_token(page, service.token)
    page.locator(f'.scene-item[data-scene-id="{scene}"]').click()
    statement = f"{HOSTILE_ID} is not on the floor"
    page.locator("#violations .statement").filter(has_text=statement).first.wait_for()
    page.click("#expand-all")
    assert page.locator("#tree .statement").filter(has_text=statement).count() == 1
    page.screenshot(path=str(tmp_path / "hostile.png"), full_page=True)

    assert page.locator("img").count() == 0
    assert page.evaluate("window.__xss") is None
    parsed = page.evaluate("id => { const t = document.createElement('template');"
                           " t.innerHTML = id; return t.content.querySelectorAll("
                           "'img[onerror]').length; }", HOSTILE_ID)
    assert parsed == 1, "the payload is HTML that makes an element when parsed"


def test_the_page_loads_nothing_from_elsewhere(service: Any, page: Any) -> None:
    requested: list[str] = []
    page.on("request", lambda request: requested.append(request.url))
    page.goto(service.url)
    page.locator("#gate").wait_for(state="visible")
    origin = service.url.rstrip("/")
    assert requested and all(url.startswith(origin) for url in requested), requested
    # the static files need no token: the page loaded before any was entered
    assert page.evaluate("typeof document.getElementById('plot').dataset.points") == "string"
