"""The source registry through real entry points, the CLI, and the lean core import.

Plugins are installed for real: a module and a ``*.dist-info`` directory with
``entry_points.txt`` are written into ``tmp_path``, which is put on ``sys.path`` (or on
``PYTHONPATH`` for a subprocess). Nothing is mocked.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

import kb_expect
from kb_expect import InputError, KnowledgeSource, SourceError, SourceRegistry, UnknownSourceError
from kb_expect.expectations.status import Status
from kb_expect.testing import install_plugin, modules_loaded

FAKE_SOURCE = '''
from kb_expect import KnowledgeSource, LogicalExpectation, Reads


class FakeSource(KnowledgeSource):
    name = "fake"
    description = "a fake source for the tests"
    reads = Reads(context=frozenset({"phase"}))

    def __init__(self, flavour="plain"):
        self.flavour = flavour

    def generate(self, scene):
        yield LogicalExpectation("fake:always", "it always holds", holds=True)
        yield LogicalExpectation(f"fake:{self.flavour}", "the scene is truthy",
                                 subjects=["scene"], holds=lambda s, t: bool(s))
'''

BROKEN_SOURCE = '''
raise ImportError("broken on purpose: libbroken is missing")
'''

NEEDY_SOURCE = '''
from kb_expect import KnowledgeSource


class NeedySource(KnowledgeSource):
    name = "needy"
    requires = (("no_such_module_xyz", "physics"),)

    def generate(self, scene):
        return []
'''

ODD_SOURCES = '''
from kb_expect import KnowledgeSource


class NotASource:
    name = "notasource"


class Misnamed(KnowledgeSource):
    name = "something_else"

    def generate(self, scene):
        return []


class Nameless(KnowledgeSource):
    def generate(self, scene):
        return []
'''

PLUGIN_MODULES = ("fake_kb_source", "broken_kb_source", "needy_kb_source", "odd_kb_source")


def install(site: Path, dist: str, modules: dict[str, str], entry_points: dict[str, str],
            version: str = "1.0") -> None:
    """Write modules and a dist-info directory registering them in kb_expect.sources."""
    install_plugin(site, dist, {"kb_expect.sources": entry_points}, modules=modules,
                   version=version)


@pytest.fixture
def site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A directory on sys.path holding the fake plugins; their modules are forgotten after."""
    install(tmp_path, "fake-kb-source", {"fake_kb_source": FAKE_SOURCE},
            {"fake": "fake_kb_source:FakeSource"})
    install(tmp_path, "broken-kb-source", {"broken_kb_source": BROKEN_SOURCE},
            {"broken": "broken_kb_source:BrokenSource"})
    install(tmp_path, "needy-kb-source", {"needy_kb_source": NEEDY_SOURCE},
            {"needy": "needy_kb_source:NeedySource"})
    install(tmp_path, "odd-kb-source", {"odd_kb_source": ODD_SOURCES},
            {"notasource": "odd_kb_source:NotASource", "misnamed": "odd_kb_source:Misnamed",
             "nameless": "odd_kb_source:Nameless"})
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in PLUGIN_MODULES:
        sys.modules.pop(name, None)


def test_names_come_from_metadata_without_importing(site: Path) -> None:
    registry = SourceRegistry()
    assert {"fake", "broken", "needy", "notasource", "misnamed"} <= set(registry.names())
    assert registry.names() == sorted(registry.names())
    # listing reads metadata only: no plugin module has been imported yet
    assert not any(name in sys.modules for name in PLUGIN_MODULES)


def test_fake_source_is_available_and_generates(site: Path) -> None:
    registry = SourceRegistry()
    info = registry.info("fake")
    assert info.available is True and info.reason is None
    assert info.target == "fake_kb_source:FakeSource"
    assert info.distribution == "fake-kb-source"
    assert info.description == "a fake source for the tests"
    assert info.reads == {"entity_types": [], "relations": [], "agents": False,
                          "context": ["phase"]}
    source = registry.create("fake")
    assert isinstance(source, KnowledgeSource)
    expectations = list(source.generate(None))
    assert [e.id for e in expectations] == ["fake:always", "fake:plain"]
    assert all(e.source == "fake" for e in expectations)
    assert [e.validate({"x": 1}, 0.0).normality for e in expectations] == [1.0, 1.0]
    assert expectations[1].validate({}, 0.0).normality == 0.0
    # options are passed to the constructor
    assert [e.id for e in registry.create("fake", flavour="spicy").generate(None)][1] == \
        "fake:spicy"
    with pytest.warns(UserWarning):  # available() loads every plugin, broken ones too
        assert "fake" in registry.available()


def test_broken_plugin_is_listed_unavailable_with_a_warning(site: Path) -> None:
    registry = SourceRegistry()
    with pytest.warns(UserWarning, match="broken"):
        info = registry.info("broken")
    assert info.name == "broken"
    assert info.available is False
    assert info.reason is not None
    assert "ImportError" in info.reason and "libbroken is missing" in info.reason
    assert info.distribution == "broken-kb-source"
    with pytest.raises(SourceError, match="not available"):
        registry.create("broken")


def test_listing_everything_survives_broken_plugins(site: Path) -> None:
    registry = SourceRegistry()
    with pytest.warns(UserWarning):
        infos = {i.name: i for i in registry.all()}
    assert infos["fake"].available
    assert not infos["broken"].available
    assert not infos["needy"].available
    assert not infos["notasource"].available
    assert not infos["misnamed"].available
    available = registry.available()
    assert "fake" in available and "broken" not in available
    json.dumps([i.to_dict() for i in infos.values()], allow_nan=False)


def test_missing_requirement_names_the_extra(site: Path) -> None:
    registry = SourceRegistry()
    info = registry.info("needy")
    assert info.available is False
    assert "no_such_module_xyz" in info.reason  # type: ignore[operator]
    assert "kb-expect[physics]" in info.reason  # type: ignore[operator]
    with pytest.raises(SourceError, match="physics"):
        registry.get("needy")


def test_target_that_is_not_a_source(site: Path) -> None:
    registry = SourceRegistry()
    with pytest.warns(UserWarning, match="not a KnowledgeSource"):
        info = registry.info("notasource")
    assert not info.available and "not a KnowledgeSource" in info.reason  # type: ignore


def test_source_registered_under_another_name(site: Path) -> None:
    registry = SourceRegistry()
    with pytest.warns(UserWarning, match="something_else"):
        info = registry.info("misnamed")
    assert not info.available and "something_else" in info.reason  # type: ignore[operator]


def test_a_source_without_a_name_is_refused(site: Path) -> None:
    registry = SourceRegistry()
    with pytest.warns(UserWarning, match="has no name"):
        info = registry.info("nameless")
    assert not info.available and info.reason is not None
    assert "odd_kb_source:Nameless has no name" in info.reason

    class Anonymous(KnowledgeSource):
        def generate(self, scene: object) -> list:
            return []

    with pytest.raises(SourceError, match="Anonymous has no name"):
        registry.register(Anonymous)
    from kb_expect.runtime.monitor import Monitor
    from kb_expect.scene.graph import SceneGraph

    with pytest.raises(SourceError, match="Anonymous has no name"):
        Monitor(SceneGraph(), [Anonymous()])


def test_unknown_source_name(site: Path) -> None:
    registry = SourceRegistry()
    with pytest.raises(UnknownSourceError, match="nosuch") as excinfo:
        registry.info("nosuch")
    assert isinstance(excinfo.value, InputError)
    assert isinstance(excinfo.value, SourceError)
    assert "fake" in str(excinfo.value)  # lists what is installed
    with pytest.raises(UnknownSourceError):
        registry.create("nosuch")


def test_register_a_class_directly() -> None:
    class Lights(KnowledgeSource):
        name = "lights_test"

        def generate(self, scene: object) -> list:
            return []

    registry = SourceRegistry(eps=[])
    assert registry.names() == []
    registry.register(Lights)
    assert registry.names() == ["lights_test"]
    assert registry.info("lights_test").available
    assert registry.info("lights_test").distribution is None
    assert isinstance(registry.create("lights_test"), Lights)
    with pytest.raises(SourceError):
        registry.register(object)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# the command line, as a subprocess
# ---------------------------------------------------------------------------------------------


def run_cli(*args: str, pythonpath: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    else:
        env.pop("PYTHONPATH", None)
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], capture_output=True,
                          text=True, env=env, timeout=60,
                          cwd=str(pythonpath) if pythonpath else None)


def test_cli_sources_json_lists_the_fake_source(site: Path) -> None:
    proc = run_cli("sources", "--format", "json", pythonpath=site)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    sources = {s["name"]: s for s in data["sources"]}
    assert sources["fake"]["available"] is True
    assert sources["fake"]["reason"] is None
    assert sources["fake"]["distribution"] == "fake-kb-source"
    assert sources["broken"]["available"] is False
    assert "libbroken" in sources["broken"]["reason"]
    assert "kb-expect[physics]" in sources["needy"]["reason"]
    assert "Traceback" not in proc.stderr


def test_cli_sources_text(site: Path) -> None:
    proc = run_cli("sources", "--format", "text", pythonpath=site)
    assert proc.returncode == 0, proc.stderr
    lines = {line.split()[0]: line for line in proc.stdout.splitlines()}
    assert "available - a fake source for the tests" in lines["fake"]
    assert "not available: cannot be imported" in lines["broken"]
    assert "not available: needs the Python module 'no_such_module_xyz'" in lines["needy"]


def test_cli_version() -> None:
    proc = run_cli("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"kb-expect {kb_expect.__version__}"
    from importlib.metadata import version

    assert kb_expect.__version__ == version("kb-expect")


def test_cli_without_command_exits_2() -> None:
    proc = run_cli()
    assert proc.returncode == 2
    assert "usage" in proc.stderr.lower()


# ---------------------------------------------------------------------------------------------
# the core imports no heavy dependency
# ---------------------------------------------------------------------------------------------

HEAVY = ("fcl", "pybullet", "rdflib", "trimesh", "matplotlib", "scipy")


def test_importing_the_core_loads_no_heavy_library() -> None:
    code = ("import kb_expect, kb_expect.cli.main, kb_expect.plugins.registry, "
            "kb_expect.tree.display\n"
            "kb_expect.SourceRegistry().names()")
    assert modules_loaded(code, HEAVY) == []


def test_the_import_probe_can_see_a_loaded_module() -> None:
    # the same probe does notice a module that is imported (here json stands in)
    assert modules_loaded("import kb_expect, json", ["json"])[:1] == ["json"]


def test_status_values_are_the_documented_strings() -> None:
    assert [s.value for s in Status] == ["valid", "unready", "stale", "failed", "invalid"]
