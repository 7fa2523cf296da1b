"""README.md and the user's pages of docs/ read as a new user reads them: every rocksweep command in
them is accepted by the parser, no two commands of one page write the same file, the README shows
a command of every kind, and the table of defaults (docs/running.md) is the vocabulary's."""
import re
import shlex
from pathlib import Path

import pytest

from rocksweep.cli.main import build_parser
from rocksweep.vocabulary import PARAMETERS

ROOT = Path(__file__).resolve().parents[2]
PAGES = ["README.md"] + sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))
TEXT = {page: (ROOT / page).read_text(encoding="utf-8") for page in PAGES}
README = TEXT["README.md"]


def _code_lines(text: str = README) -> list[str]:
    lines, inside, joined = [], False, ""
    for line in text.splitlines():
        if line.startswith("```"):
            inside = not inside
            continue
        if inside:
            joined += line.split("  #")[0].rstrip()
            if joined.endswith("\\"):
                joined = joined[:-1] + " "
                continue
            lines.append(joined.strip())
            joined = ""
    return lines


def _block_commands(text: str = README) -> list[list[str]]:
    """argv (after `rocksweep`) of every command in the code blocks."""
    found = []
    for line in _code_lines(text):
        for part in line.split("&&"):
            match = re.search(r"(?:^|-m )rocksweep (.*)$", part.strip())
            if match:
                found.append(shlex.split(match.group(1)))
    return found


def _commands(text: str = README) -> list[list[str]]:
    """The code blocks' commands and those quoted in the text (`rocksweep cell --A_h 2 ...`; a bare
    mention of a command, `rocksweep cell`, is not a command to run)."""
    found = _block_commands(text)
    for quoted in re.findall(r"`rocksweep ([^`]+)`", text):
        argv = shlex.split(quoted)
        if len(argv) > 1 and "COMMAND" not in argv and "--help" not in argv:
            found.append(argv)
    return found


def test_the_readme_has_commands_of_every_kind():
    kinds = {argv[0] for argv in _commands()}
    assert {"run", "cell", "plot", "bifurcation", "status"} <= kinds


@pytest.mark.parametrize("page, argv", [(page, argv) for page in PAGES for argv in _commands(TEXT[page])],
                         ids=lambda x: x if isinstance(x, str) else " ".join(x)[:60])
def test_every_command_of_the_readme_and_the_docs_parses(page, argv):
    build_parser().parse_args(argv)


@pytest.mark.parametrize("page", PAGES)
def test_no_two_commands_of_a_page_write_the_same_file(page):
    written = []
    for args in _block_commands(TEXT[page]):
        written += [args[i + 1] for i, a in enumerate(args[:-1]) if a in ("--out", "--plot")]
    assert len(written) == len(set(written)), written
    if page == "README.md":
        assert written


def test_the_readme_links_only_pages_that_exist():
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README):
        assert (ROOT / target).exists(), target


def test_the_table_of_defaults_is_the_vocabulary():
    running = TEXT["docs/running.md"]
    for name, parameter in PARAMETERS.items():
        row = re.search(rf"^\| `{name}` \| (.*) \| (.*) \| (.*) \|$", running, flags=re.MULTILINE)
        assert row, name
        long_name, units, default = row.groups()
        assert long_name == parameter.long_name and units == parameter.units and default == parameter.default_text
