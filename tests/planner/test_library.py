"""Prompt library: coverage of all MetaWorld v3 tasks, schema errors that name the task and the field."""

import copy
import json

import metaworld
import pytest

from robocot_jax.planner.library import (
    LIBRARY_PATH, MAX_WORDS, LibraryError, get_prompts, load_library, parse_library, read_template,
)

PAPER_TASKS = ["drawer-open-v3", "drawer-close-v3", "window-open-v3", "window-close-v3", "faucet-open-v3",
               "faucet-close-v3", "door-open-v3", "door-close-v3", "button-press-topdown-v3", "soccer-v3"]


@pytest.fixture(scope="module")
def doc():
    return json.loads(LIBRARY_PATH.read_text())


def test_library_covers_every_metaworld_v3_task_paper_tasks_first():
    library = load_library()
    assert set(library.tasks) == set(metaworld.ALL_V3_ENVIRONMENTS)
    assert list(library.tasks[:10]) == PAPER_TASKS == list(library.paper_tasks)


def test_entries_fit_the_paper_style():
    for task in load_library().tasks:
        p = get_prompts(task)
        assert 3 <= len(p.subgoals) <= 5 and 2 <= len(p.failures) <= 3, task
        assert all(s.startswith("the ") and len(s.split()) <= MAX_WORDS for s in (*p.subgoals, *p.failures)), task
        assert p.source == "hand-written", task  # every entry in this version was written by hand
        assert not set(p.subgoals) & set(p.failures), task


def test_soccer_matches_the_papers_public_prompts():
    p = get_prompts("soccer-v3")
    assert p.subgoals == ("the robot hand moves towards soccer", "the robot hand pushes soccer into the net",
                          "the soccer is in the net")
    assert p.failures == ("the robot hand is moving away from soccer", "the robot hand is at the top of soccer")


@pytest.mark.parametrize("mutate, expected", [
    (lambda e: e.pop("success"), "task 'drawer-close-v3': missing field 'success'"),
    (lambda e: e.update(subgoals=["only one"]), "task 'drawer-close-v3': field 'subgoals' must be a list of 3-5"),
    (lambda e: e.update(failures="not a list"), "task 'drawer-close-v3': field 'failures' must be a list of 2-4"),
    (lambda e: e.update(failures=[f"the hand fails in way {i}" for i in range(5)]),
     "task 'drawer-close-v3': field 'failures' must be a list of 2-4"),
    (lambda e: e["failures"].__setitem__(0, ""), "task 'drawer-close-v3': field 'failures[0]' must be a non-empty"),
    (lambda e: e.update(success="word " * 17), "task 'drawer-close-v3': field 'success' has 17 words"),
    (lambda e: e.update(source="gpt"), "task 'drawer-close-v3': field 'source' must be 'hand-written' or 'vlm:"),
    (lambda e: e.update(subgaols=[]), "task 'drawer-close-v3': unknown field(s) ['subgaols']"),
    (lambda e: e["subgoals"].append(e["subgoals"][0]), "task 'drawer-close-v3': field 'subgoals' repeats"),
])
def test_malformed_entry_names_task_and_field(doc, mutate, expected):
    bad = copy.deepcopy(doc)
    mutate(bad["tasks"]["drawer-close-v3"])
    with pytest.raises(LibraryError, match="^" + __import__("re").escape(expected)):
        parse_library(bad)


def test_bad_document_level_fields(doc):
    with pytest.raises(LibraryError, match="schema_version must be 1; got 2"):
        parse_library({**doc, "schema_version": 2})
    with pytest.raises(LibraryError, match=r"paper task\(s\) \['soccer-v3'\]"):
        parse_library({**doc, "tasks": {k: v for k, v in doc["tasks"].items() if k != "soccer-v3"}})
    with pytest.raises(LibraryError, match="'template' must name a file"):
        parse_library({**doc, "template": "templates/missing.txt"})


def test_unknown_task_and_template_errors():
    with pytest.raises(LibraryError, match="task 'drawer-opn-v3' is not in the prompt library"):
        get_prompts("drawer-opn-v3")
    with pytest.raises(LibraryError, match="prompt template 'nope.txt' not found"):
        read_template("nope.txt")
    assert "{instruction}" in read_template(load_library().template)
