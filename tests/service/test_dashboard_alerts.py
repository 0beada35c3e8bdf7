"""The dashboard marks alerts on its plot, live, from a real server's stream.

No built-in source raises a critical expectation, so the server here has one more source,
installed for real as a plug-in (a module and a ``*.dist-info`` registering it in the
``kb_expect.sources`` entry-point group, on ``PYTHONPATH`` for the server's process):
``smoke``, whose one expectation "there is no smoke" is critical. Setting the context
``smoke`` raises its alarm at once; clearing it clears the alarm. The plot must show a raised
and a cleared marker, without a reload, matching the alerts of the scene's history.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from kb_expect.testing import install_plugin

from . import test_dashboard
from .conftest import TOKEN, ServerProcess, start_server

browser = test_dashboard.browser  # the dashboard tests' fixtures: one headless Chromium,
page = test_dashboard.page  # a fresh page that fails the test on any error of the page

SMOKE_SOURCE = '''
from kb_expect import KnowledgeSource, LogicalExpectation, Reads


class Smoke(KnowledgeSource):
    name = "smoke"
    description = "no smoke anywhere (critical)"
    reads = Reads()

    def generate(self, scene):
        yield LogicalExpectation("smoke:none", "there is no smoke", critical=1.0,
                                 holds=lambda scene, t: not scene.context.get("smoke", False))
'''

WORLD: dict[str, Any] = {
    "format": "kb-expect/world@1", "name": "hall", "time": 0.0,
    "regions": [{"id": "hall", "type": "Hallway",
                 "box": {"center": [0.0, 0.0, 1.0], "size": [4.0, 4.0, 2.0]}}],
}


@pytest.fixture(scope="module")
def smoky_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    site = tmp_path_factory.mktemp("site")
    install_plugin(site, "smoke-kb-source",
                   {"kb_expect.sources": {"smoke": "smoke_kb_source:Smoke"}},
                   modules={"smoke_kb_source": SMOKE_SOURCE})
    server = start_server(tmp_path_factory.mktemp("smoky") / "state",
                          env={"PYTHONPATH": str(site)})
    yield server
    assert server.stop() == 0


def test_alerts_are_marked_on_the_plot_as_they_come(
        smoky_server: ServerProcess, page: Any, tmp_path: Path) -> None:
    with httpx.Client(base_url=smoky_server.url, timeout=60.0,
                      headers={"Authorization": f"Bearer {TOKEN}"}) as api:
        answer = api.post("/scenes", json={"world": WORLD, "id": "hall",
                                           "sources": ["smoke", "geometry"]})
        assert answer.status_code == 201, answer.text
        page.goto(smoky_server.url + "/")
        test_dashboard._enter_token(page, TOKEN)
        page.locator('.scene-item[data-scene-id="hall"]').click()
        page.locator("#tree details.category").first.wait_for()
        assert page.locator("#plot .alert").count() == 0

        # smoke: the critical expectation's alarm is raised at once, and marked
        assert api.post("/scenes/hall/events",
                        json={"t": 1.0, "context": {"smoke": True}}).status_code == 200
        test_dashboard.wait_until(page, "document.getElementById('plot').dataset.alerts === '1'")
        raised = page.locator("#plot .alert")
        assert raised.count() == 1
        assert "raised" in (raised.first.get_attribute("class") or "")
        page.screenshot(path=str(tmp_path / "alarm.png"), full_page=True)

        # the smoke clears: the alarm is cleared, a second marker
        assert api.post("/scenes/hall/events",
                        json={"t": 2.0, "context": {"smoke": False}}).status_code == 200
        test_dashboard.wait_until(page, "document.getElementById('plot').dataset.alerts === '2'")
        history = api.get("/scenes/hall/history").json()
        alerts = [(a["kind"], a["state"], a["node"]) for line in history
                  for a in line.get("alerts", [])]
        assert alerts == [("critical", "raised", "smoke:none"),
                          ("critical", "cleared", "smoke:none")]
        assert page.locator("#plot .alert").count() == 2
        # and the tree and the violations follow: nothing violated any more
        test_dashboard.wait_until(page, "document.querySelectorAll('#violations li').length === 0")
        assert page.locator("#scene-normality").text_content() == "1.00"
        assert page.locator('#tree .leaf[data-id="smoke:none"] .badge').text_content() == "1.00"
        page.screenshot(path=str(tmp_path / "cleared.png"), full_page=True)
