"""The ontology index cache: the same answers with and without it, and never an error.

Every test points ``KB_EXPECT_CACHE`` at its own folder, so the user's cache is neither
read nor written. "Cold" is a load that finds no entry (it parses, then writes one);
"warm" is one that reads the entry. The answers compared are every question an
:class:`Ontology` answers, and the storage rules read from its graph.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rdflib")

from rdflib.compare import isomorphic  # noqa: E402

from kb_expect.errors import InputError  # noqa: E402
from kb_expect.ontology.hierarchy import DEFAULT_ONTOLOGY, KNOWROB_NS, Ontology, cache_folder  # noqa: E402
from kb_expect.sources.storage.rules import StorageRules  # noqa: E402
from kb_expect.testing import chattr_immutable

ROOT = Path(__file__).resolve().parents[2]

USER_TTL = """\
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix skos: <http://www.w3.org/2004/02/skos/core#> .
@prefix kbx: <https://kb-expect.dev/ontology/household#> .
@prefix knowrob: <http://knowrob.org/kb/knowrob.owl#> .
@prefix my: <https://example.org/mine#> .
@prefix other: <https://example.org/other#> .

my:Gadget a owl:Class ; rdfs:label "Gerät"@de, "gadget"@en, "thing" .
my:Toaster a owl:Class ; rdfs:subClassOf my:Gadget, my:KitchenThing ;
    skos:exactMatch knowrob:Toaster ; rdfs:label "toaster" .
my:KitchenThing a owl:Class ; owl:equivalentClass other:KitchenStuff .
other:KitchenStuff a owl:Class ; rdfs:label "Küchenzeug"@de .
other:Toaster a owl:Class ; rdfs:subClassOf other:KitchenStuff ; rdfs:label "other toaster" .
my:Cheese a owl:Class ; rdfs:subClassOf my:Food ; kbx:knowrobClass knowrob:Cheese .
my:Food a owl:Class .
knowrob:Bread a owl:Class ; rdfs:subClassOf my:Food .
<#Local> a owl:Class ; rdfs:subClassOf my:Gadget .
my:Fridge a owl:Class ; rdfs:subClassOf [ a owl:Restriction ;
    owl:onProperty knowrob:typePrimaryFunction-StoragePlaceFor ; owl:someValuesFrom my:Food ] .
my:Cheese rdfs:subClassOf [ owl:complementOf [ a owl:Restriction ;
    owl:onProperty kbx:placedOn ; owl:someValuesFrom my:Gadget ] ] .
"""


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh, empty cache folder for this test (not yet created)."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("KB_EXPECT_CACHE", str(folder))
    return folder


@pytest.fixture
def user_file(tmp_path: Path) -> Path:
    path = tmp_path / "mine" / "user.ttl"
    path.parent.mkdir()
    path.write_text(USER_TTL, encoding="utf-8")
    return path


def entries(folder: Path) -> list[Path]:
    """The cache's files, temporary ones included (none should be left)."""
    return sorted(folder.iterdir()) if folder.is_dir() else []


def answers(onto: Ontology) -> dict[str, Any]:
    """Every answer the ontology gives, and the storage rules read from its graph."""
    names = onto.classes()
    out: dict[str, Any] = {"classes": names, "len": len(onto), "repr": repr(onto),
                           "files": onto.files, "contains": [n in onto for n in names]}
    for name in names:
        out[name] = (onto.known(name), onto.iri(name), onto.label(name),
                     onto.knowrob_class(name), sorted(onto.direct_superclasses(name)),
                     sorted(onto.superclasses(name)), sorted(onto.subclasses(name)))
    pairs = [(a, b) for a in names for b in names if onto.is_a(a, b)]
    out["is_a"] = pairs
    out["chains"] = [onto.chain(a, b) for a, b in pairs]
    out["unknown"] = (onto.known("Mlik"), onto.is_a("Mlik", names[0]),
                      onto.chain("Mlik", names[0]), onto.knowrob_class("Mlik"))
    with pytest.raises(InputError) as info:
        onto.label("Mlik")
    out["unknown_error"] = str(info.value)  # with the close names it suggests
    rules = StorageRules(onto)  # not StorageRules.of: its cache is per ontology object
    out["rules"] = (rules.rules, rules.skipped, rules.places(),
                    [rules.places_of(n) for n in names], [rules.forbidden_for(n) for n in names])
    return out


def same_graph(a: Ontology, b: Ontology) -> bool:
    return isomorphic(a.graph, b.graph) and \
        sorted(a.graph.namespaces()) == sorted(b.graph.namespaces())


def cold_then_warm(files: list[Path], cache: Path) -> tuple[Ontology, Ontology]:
    """A load that writes the cache, then one that reads it (checked to have read it)."""
    assert entries(cache) == []
    cold = Ontology.load(files)
    written = entries(cache)
    assert len(written) == len(set(files)), written
    assert all(p.name.startswith("ontology-") and p.suffix == ".idx" for p in written)
    stamps = [(p.stat().st_ino, p.read_bytes()) for p in written]  # a rewrite is a new inode
    warm = Ontology.load(files)
    assert [(p.stat().st_ino, p.read_bytes()) for p in entries(cache)] == stamps
    assert not warm._graph.parsed  # the index came from the cache: nothing parsed yet
    return cold, warm


# ---------------------------------------------------------------------------------------
# the same answers
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["default", "user", "default+user", "user+default"])
def test_warm_answers_are_the_cold_answers(cache: Path, user_file: Path, which: str) -> None:
    files = [DEFAULT_ONTOLOGY if part == "default" else user_file
             for part in which.split("+")]
    cold, warm = cold_then_warm(files, cache)
    expected = answers(cold)
    assert answers(warm) == expected
    assert same_graph(cold, warm)
    assert warm._graph.parsed
    if "user" in which:
        assert expected["rules"][0], "the user file's storage rule was read"


def test_the_user_file_is_indexed_as_it_says(cache: Path, user_file: Path) -> None:
    # the cases the cache must carry: labels by language, links, equivalence, relative IRIs
    for onto in cold_then_warm([user_file], cache):
        assert onto.label("Gadget") == "gadget"
        assert onto.label("KitchenStuff") == "Küchenzeug"
        assert onto.iri("Toaster") == "https://example.org/mine#Toaster"  # the first by IRI
        assert onto.label("Toaster") == "toaster"
        assert onto.direct_superclasses("Toaster") == {"Gadget", "KitchenThing",
                                                       "KitchenStuff"}
        assert onto.is_a("KitchenStuff", "KitchenThing")
        assert onto.knowrob_class("Toaster") == KNOWROB_NS + "Toaster"
        assert onto.knowrob_class("Cheese") == KNOWROB_NS + "Cheese"
        assert onto.knowrob_class("Bread") == KNOWROB_NS + "Bread"
        assert onto.iri("Local") == user_file.resolve().as_uri() + "#Local"
        assert [p.place for p in StorageRules(onto).places_of("Cheese")] == ["Fridge"]


def test_files_merge_the_same_way_cold_and_warm(cache: Path, tmp_path: Path) -> None:
    first, second = tmp_path / "first.ttl", tmp_path / "second.ttl"
    prefixes = ("@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
                "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
                "@prefix skos: <http://www.w3.org/2004/02/skos/core#> .\n")
    knowrob = "http://knowrob.org/kb/knowrob.owl#"
    first.write_text(prefixes + "<urn:a#X> a owl:Class ; rdfs:subClassOf <urn:a#A> .\n"
                     f"<urn:a#Y> a owl:Class ; rdfs:label 'y1' ; skos:exactMatch <{knowrob}Y1> .\n")
    second.write_text(prefixes + "<urn:b#X> a owl:Class ; rdfs:subClassOf <urn:b#B> ;\n"
                      f"  rdfs:label 'x' ; skos:exactMatch <{knowrob}X> .\n"
                      f"<urn:b#Y> a owl:Class ; rdfs:label 'y2' ;\n"
                      f"  skos:exactMatch <{knowrob}Y2> .\n")
    for onto in cold_then_warm([first, second], cache):
        # each of a name's IRI, label and link comes from the first file that has one
        assert onto.iri("X") == "urn:a#X" and onto.iri("Y") == "urn:a#Y"
        assert onto.direct_superclasses("X") == {"A", "B"}  # united
        assert onto.label("X") == "x" and onto.knowrob_class("X") == knowrob + "X"
        assert onto.label("Y") == "y1" and onto.knowrob_class("Y") == knowrob + "Y1"
        assert len(onto.graph) == 12  # both files


def test_a_warm_ontology_parses_only_when_the_graph_is_asked_for(cache: Path,
                                                                 user_file: Path) -> None:
    _, warm = cold_then_warm([user_file], cache)
    more = warm.with_classes({"Espresso": ["Food"]})
    assert more.is_a("Espresso", "Food") and not warm._graph.parsed
    user_file.write_text("not turtle at all")  # the graph is of the bytes read at load
    assert more.graph is warm.graph
    assert [p.place for p in StorageRules(more).places_of("Espresso")] == ["Fridge"]


def test_a_valid_entry_is_believed(cache: Path, user_file: Path) -> None:
    # the key covers every input of the index, so a valid entry is used as it is: shown
    # here with a doctored one (an entry can change answers, never run code)
    Ontology.load([user_file])
    (entry,) = entries(cache)
    head, body = entry.read_bytes().split(b"\n", 1)
    body = body.replace(b'"gadget"', b'"doctored"')
    header = json.loads(head) | {"bytes": len(body),
                                 "sha256": hashlib.sha256(body).hexdigest()}
    entry.write_bytes(json.dumps(header).encode() + b"\n" + body)
    assert Ontology.load([user_file]).label("Gadget") == "doctored"


# ---------------------------------------------------------------------------------------
# bad entries, bad folders
# ---------------------------------------------------------------------------------------


def _reheader(raw: bytes, **changes: object) -> bytes:
    head, body = raw.split(b"\n", 1)
    return json.dumps(json.loads(head) | changes).encode() + b"\n" + body


def _rebody(raw: bytes, body: bytes) -> bytes:
    """A header that checks out for another body: only the body's shape can refuse it."""
    return _reheader(raw, bytes=len(body), sha256=hashlib.sha256(body).hexdigest()) \
        .split(b"\n", 1)[0] + b"\n" + body


def _flip(raw: bytes) -> bytes:
    at = raw.rindex(b"household#Cup")
    return raw[:at] + b"H" + raw[at + 1:]


BAD_ENTRIES: dict[str, Callable[[bytes], bytes]] = {
    "empty": lambda raw: b"",
    "truncated": lambda raw: raw[:len(raw) // 2],
    "the header only": lambda raw: raw.split(b"\n", 1)[0] + b"\n",
    "one byte changed": _flip,
    "one byte more": lambda raw: raw + b" ",
    "binary junk": lambda raw: b"\xff\xfe\x00\x80junk" * 100,
    "a pickle": lambda raw: pickle.dumps({"classes": []}),
    "another format": lambda raw: _reheader(raw, format="kb-expect/ontology-index@0"),
    "another key": lambda raw: _reheader(raw, key="0" * 64),
    "a header that is a list": lambda raw: b"[]\n" + raw.split(b"\n", 1)[1],
    "an unknown superclass": lambda raw: _rebody(
        raw, b'{"classes":[["A","urn:x#A",["Nosuch"],null,null]]}\n'),
    "a row too short": lambda raw: _rebody(raw, b'{"classes":[["A","urn:x#A",[]]]}\n'),
    "a name twice": lambda raw: _rebody(
        raw, b'{"classes":[["A","urn:x#A",[],null,null],["A","urn:y#A",[],null,null]]}\n'),
    "a number for a label": lambda raw: _rebody(
        raw, b'{"classes":[["A","urn:x#A",[],3,null]]}\n'),
    "deeply nested": lambda raw: _rebody(raw, b"[" * 100_000 + b"]" * 100_000),
}


@pytest.mark.parametrize("damage", list(BAD_ENTRIES))
def test_a_bad_entry_is_ignored_and_written_again(cache: Path, damage: str) -> None:
    good_answers = answers(Ontology.load([DEFAULT_ONTOLOGY]))
    (entry,) = entries(cache)
    good = entry.read_bytes()
    entry.write_bytes(BAD_ENTRIES[damage](good))
    again = Ontology.load([DEFAULT_ONTOLOGY])
    assert again._graph.parsed  # parsed, not read
    assert answers(again) == good_answers
    assert entries(cache) == [entry] and entry.read_bytes() == good


def test_a_folder_where_the_entry_should_be(cache: Path) -> None:
    expected = answers(Ontology.load([DEFAULT_ONTOLOGY]))
    (entry,) = entries(cache)
    entry.unlink()
    entry.mkdir()
    assert answers(Ontology.load([DEFAULT_ONTOLOGY])) == expected
    assert entries(cache) == [entry] and entry.is_dir()  # no temporary file left behind


@pytest.mark.parametrize("where", ["a file", "under a file", "read-only", "a name too long"])
def test_an_unusable_folder_only_means_parsing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               user_file: Path, where: str) -> None:
    monkeypatch.setenv("KB_EXPECT_CACHE", str(tmp_path / "good"))
    expected = answers(Ontology.load([DEFAULT_ONTOLOGY, user_file]))
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder")
    folder = {"a file": blocker, "under a file": blocker / "cache",
              "read-only": tmp_path / "ro", "a name too long": tmp_path / ("x" * 300)}[where]
    if where == "read-only":
        folder.mkdir(mode=0o500)
        # root writes past the mode bits; an immutable folder stops root too
        if os.access(folder, os.W_OK) and not chattr_immutable(True, folder):
            pytest.skip("this user can write to a read-only folder, and chattr +i fails")
    monkeypatch.setenv("KB_EXPECT_CACHE", str(folder))
    try:
        for _ in range(2):
            onto = Ontology.load([DEFAULT_ONTOLOGY, user_file])
            assert onto._graph.parsed and answers(onto) == expected
    finally:
        if where == "read-only":
            chattr_immutable(False, folder)
    assert blocker.read_text() == "a file, not a folder"
    if where == "read-only":
        assert entries(folder) == []


def test_a_changed_file_is_a_new_key(cache: Path, user_file: Path) -> None:
    before = Ontology.load([user_file])
    assert not before.is_a("Cheese", "Gadget")
    user_file.write_text(USER_TTL + "my:Cheese rdfs:subClassOf my:Gadget .\n",
                         encoding="utf-8")
    after = Ontology.load([user_file])
    assert after._graph.parsed  # parsed: the old entry does not fit the new bytes
    assert after.is_a("Cheese", "Gadget")
    assert len(entries(cache)) == 2
    user_file.write_text(USER_TTL, encoding="utf-8")  # back: the first entry fits again
    back = Ontology.load([user_file])
    assert not back._graph.parsed and not back.is_a("Cheese", "Gadget")


def test_the_same_bytes_elsewhere_are_another_key(cache: Path, user_file: Path,
                                                  tmp_path: Path) -> None:
    # <#Local> resolves against the file's location, so the location is part of the key
    copy = tmp_path / "copy.ttl"
    copy.write_bytes(user_file.read_bytes())
    here, there = Ontology.load([user_file]), Ontology.load([copy])
    assert here.iri("Local") != there.iri("Local")
    assert there.iri("Local") == copy.resolve().as_uri() + "#Local"
    assert len(entries(cache)) == 2
    assert Ontology.load([copy]).iri("Local") == there.iri("Local")


def test_a_bad_file_is_refused_every_time_and_never_cached(cache: Path,
                                                           tmp_path: Path) -> None:
    path = tmp_path / "broken.ttl"
    path.write_text("@prefix a: <urn:a#> .\na:A a a:B\na:C a a:D .\n")
    messages = []
    for _ in range(2):
        with pytest.raises(InputError) as info:
            Ontology.load([path])
        messages.append((str(info.value), info.value.line))
    assert messages[0] == messages[1] and messages[0][1] == 3
    assert entries(cache) == []


def test_the_size_limit_holds_with_an_entry(cache: Path, user_file: Path) -> None:
    Ontology.load([user_file])
    with pytest.raises(InputError, match="more than the limit of 100"):
        Ontology.load([user_file], max_bytes=100)


# ---------------------------------------------------------------------------------------
# the folder, and processes
# ---------------------------------------------------------------------------------------


def test_the_cache_folder(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("KB_EXPECT_CACHE", str(tmp_path / "own"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_folder() == tmp_path / "own"
    monkeypatch.setenv("KB_EXPECT_CACHE", "")  # empty is unset
    assert cache_folder() == tmp_path / "xdg" / "kb-expect"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/xdg")  # ignored, as XDG says
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_folder() == tmp_path / "home" / ".cache" / "kb-expect"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_folder() == tmp_path / "home" / ".cache" / "kb-expect"


def _run(code: str, folder: Path) -> subprocess.CompletedProcess[str]:
    env = os.environ | {"KB_EXPECT_CACHE": str(folder)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=ROOT, env=env)


def test_a_warm_process_loads_a_world_without_rdflib(tmp_path: Path) -> None:
    code = ("import sys; from kb_expect.io.world import load_world; "
            "scene = load_world('worlds/breakfast.yaml'); "
            "print(len(scene.ontology), 'rdflib' in sys.modules)")
    folder = tmp_path / "cache"
    cold, warm = _run(code, folder), _run(code, folder)
    assert cold.returncode == 0 and warm.returncode == 0, cold.stderr + warm.stderr
    classes, cold_rdflib = cold.stdout.split()
    assert cold_rdflib == "True"
    assert warm.stdout.split() == [classes, "False"]
    assert cold.stderr == warm.stderr == ""


def test_check_gives_the_same_output_whatever_the_cache(tmp_path: Path) -> None:
    # cold, warm, and with a folder that cannot be used: same output, no error
    code = ("import sys; from kb_expect.cli.main import main; "
            "rc = main(['check', 'worlds/breakfast.yaml', '--format', 'json']); "
            "print('rdflib' in sys.modules, rc, file=sys.stderr)")
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    folder = tmp_path / "cache"
    runs = [_run(code, folder), _run(code, folder), _run(code, blocker / "cache")]
    assert [r.stderr.split() for r in runs] == [["True", "0"], ["False", "0"], ["True", "0"]]
    assert runs[0].stdout and runs[0].stdout == runs[1].stdout == runs[2].stdout
    assert not blocker.read_text()


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_warm_ontology_can_be_copied_and_pickled(cache: Path, user_file: Path,
                                                   how: str) -> None:
    # as before the cache: an ontology may be sent to another process
    import copy

    cold, warm = cold_then_warm([user_file], cache)
    twin = pickle.loads(pickle.dumps(warm)) if how == "pickle" else copy.deepcopy(warm)
    assert not twin._graph.parsed
    assert answers(twin) == answers(cold) and same_graph(twin, cold)
    assert not warm._graph.parsed  # the copy parsed its own graph


def test_the_cache_keeps_the_most_recently_used_entries(cache: Path, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    # every file loaded gets an entry, temporary ones too: the cache must stay bounded
    import time

    from kb_expect.ontology import hierarchy as ontology

    monkeypatch.setattr(ontology, "_CACHE_MAX_ENTRIES", 3)
    files = []
    for i in range(6):
        path = tmp_path / f"o{i}.ttl"
        path.write_text(f"<urn:x#C{i}> a <http://www.w3.org/2002/07/owl#Class> .\n")
        files.append(path)
    cache.mkdir()
    stale = cache / ".ontology-dead.tmp"  # what a process killed while writing leaves
    stale.write_text("half an entry")
    os.utime(stale, (0, 0))
    fresh = cache / ".ontology-busy.tmp"  # another process is writing this one now
    fresh.write_text("")
    other = cache / "notes.txt"
    other.write_text("not the cache's")
    for i, path in enumerate(files):
        Ontology.load([path])
        time.sleep(0.02)  # file times are as coarse as the kernel's tick
        if i >= 1:
            assert not Ontology.load([files[0]])._graph.parsed  # a hit: o0 is used again
            time.sleep(0.02)
    names = {p.name for p in entries(cache)}
    assert names >= {".ontology-busy.tmp", "notes.txt"} and ".ontology-dead.tmp" not in names
    kept = [p for p in entries(cache) if p.suffix == ".idx"]
    assert len(kept) == 3
    survivors = {json.loads(p.read_bytes().split(b"\n")[0])["file"] for p in kept}
    assert survivors == {str(files[0]), str(files[4]), str(files[5])}
