"""The README's command-line reference follows the CLI's parser: every subcommand the parser
defines has its section, and every option of it is named there, so the reference cannot go
stale when a command or an option is added."""

import argparse
import re
from pathlib import Path

import pytest

from workbench.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(subs) == 1, "the CLI has one level of subcommands"
    return dict(subs[0].choices)


SUBCOMMANDS = _subcommands()


def _reference() -> str:
    start = README.index("## Command-line reference")
    end = README.index("\n## ", start + 1)
    return README[start:end]


def _section(name: str) -> str:
    ref = _reference()
    m = re.search(rf"^### workbench {re.escape(name)}\s*$", ref, re.M)
    assert m, f"README's command-line reference has no '### workbench {name}' section"
    nxt = re.search(r"^### ", ref[m.end() :], re.M)
    return ref[m.end() : m.end() + nxt.start()] if nxt else ref[m.end() :]


def test_the_parser_defines_the_commands_we_expect_to_find():
    # a guard on the test itself: the parser is read, not an empty list
    assert {"model", "solve", "dsm", "study", "serve", "replay"} <= set(SUBCOMMANDS)


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_subcommand_has_its_section_in_the_readme(name):
    body = _section(name)
    assert f"workbench {name}" in body, f"the section of {name} shows no usage line"


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_option_of_a_subcommand_is_named_in_its_section(name):
    body = _section(name)
    missing = []
    for action in SUBCOMMANDS[name]._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        longs = [o for o in action.option_strings if o.startswith("--")]
        if longs and not any(re.search(rf"{re.escape(o)}(?![\w-])", body) for o in longs):
            missing.append(longs[0])
        if not action.option_strings and action.choices:  # e.g. sessions list|show|...
            missing += [c for c in action.choices if not re.search(rf"\b{re.escape(c)}\b", body)]
    assert not missing, f"README's section of 'workbench {name}' does not name {missing}"
