"""README.md read as a new user reads it: every rocksweep command in it is accepted by the parser,
no two of its commands write the same file, and its table of defaults is the vocabulary's."""
import re
import shlex
from pathlib import Path

import pytest

from rocksweep.cli.main import build_parser
from rocksweep.vocabulary import PARAMETERS

README = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")


def _code_lines() -> list[str]:
    lines, inside, joined = [], False, ""
    for line in README.splitlines():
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


def _block_commands() -> list[list[str]]:
    """argv (after `rocksweep`) of every command in the code blocks."""
    found = []
    for line in _code_lines():
        for part in line.split("&&"):
            match = re.search(r"(?:^|-m )rocksweep (.*)$", part.strip())
            if match:
                found.append(shlex.split(match.group(1)))
    return found


def _commands() -> list[list[str]]:
    """The code blocks' commands and those quoted in the text (`rocksweep cell --A_h 2 ...`; a bare
    mention of a command, `rocksweep cell`, is not a command to run)."""
    found = _block_commands()
    for quoted in re.findall(r"`rocksweep ([^`]+)`", README):
        argv = shlex.split(quoted)
        if len(argv) > 1 and "COMMAND" not in argv and "--help" not in argv:
            found.append(argv)
    return found


def test_the_readme_has_commands_of_every_kind():
    kinds = {argv[0] for argv in _commands()}
    assert {"run", "cell", "plot", "bifurcation", "status"} <= kinds


@pytest.mark.parametrize("argv", _commands(), ids=lambda argv: " ".join(argv)[:60])
def test_every_readme_command_parses(argv):
    build_parser().parse_args(argv)


def test_no_two_readme_commands_write_the_same_file():
    written = []
    for args in _block_commands():
        written += [args[i + 1] for i, a in enumerate(args[:-1]) if a in ("--out", "--plot")]
    assert written and len(written) == len(set(written)), written


def test_the_table_of_defaults_is_the_vocabulary():
    for name, parameter in PARAMETERS.items():
        row = re.search(rf"^\| `{name}` \| (.*) \| (.*) \| (.*) \|$", README, flags=re.MULTILINE)
        assert row, name
        long_name, units, default = row.groups()
        assert long_name == parameter.long_name and units == parameter.units and default == parameter.default_text
