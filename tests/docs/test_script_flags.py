"""Every script and benchmark refuses abbreviated options, as the command line does: a typo such as
`--t_en` must be an error, not another flag it happens to start."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def parsers_without_allow_abbrev(path: Path) -> list[int]:
    """Lines of ``path`` that make an ``ArgumentParser`` without ``allow_abbrev=False``."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) == "ArgumentParser":
            flags = {k.arg: k.value for k in node.keywords}
            value = flags.get("allow_abbrev")
            if not (isinstance(value, ast.Constant) and value.value is False):
                lines.append(node.lineno)
    return lines


def test_every_script_and_benchmark_parser_refuses_abbreviations():
    files = sorted((ROOT / "scripts").glob("*.py")) + sorted((ROOT / "benchmarks").glob("*.py"))
    assert files
    offenders = {str(p.relative_to(ROOT)): lines for p in files if (lines := parsers_without_allow_abbrev(p))}
    assert not offenders, offenders


def test_the_check_sees_a_parser_that_allows_them(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import argparse\np = argparse.ArgumentParser(description='x')\n"
                   "q = argparse.ArgumentParser(allow_abbrev=False)\n")
    assert parsers_without_allow_abbrev(bad) == [2]
