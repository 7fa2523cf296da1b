"""Jobs whose fingerprints must not change: every job file of the repository, the tests' jobs, and
random jobs made from a seed (long axes, odd floats, ranges, linspaces, robustness tables).

An atlas stores its job's fingerprint and a resume compares it, so a fingerprint that changed
would refuse every atlas made before. ``tests/jobs_fingerprints.json`` holds the fingerprints
that the job parser of commit a65d2d6 (before the axes became numpy arrays) gave these jobs,
recorded by running this file with that tree first on the path::

    git archive a65d2d6 | tar -x -C /tmp/base_jobmem
    PYTHONPATH=/tmp/base_jobmem python tests/jobs_corpus.py --record tests/jobs_fingerprints.json

``tests/test_jobs_fingerprints.py`` parses the same jobs with today's parser and compares.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

HEAD = """schema_version = 1
name = "corpus"
{block}
[parameters]
{parameters}
[grid]
{grid}
[settings]
{settings}
[output]
strobe_points = {strobe}
{robustness}"""

# floats that json and repr write in unusual ways, each inside the rule of the axes below
ODD_FLOATS = (5e-324, 1e-300, 2.2250738585072014e-308, -0.0, 1e-05, 1.5e-07, 0.1, 1 / 3, 123.456789012345678,
              999.9999999999999, 1e-16, 7e-10, 2.5e-05, 0.30000000000000004)


def _text(value: float) -> str:
    return repr(float(value))


def _axis(rng: np.random.Generator, name: str, long: bool) -> str:
    """One axis of ``name`` (A_h, A_v or Phi_h: rules [-1e3, 1e3]) in a random form."""
    form = rng.integers(0, 3)
    if form == 0:   # {start, stop, step}, decimal steps whose float sums are noisy
        step = float(rng.choice([0.02, 0.1, 0.05, 0.001, 0.3, 1e-05, 0.0007]))
        count = int(rng.integers(50_000, 200_000) if long else rng.integers(1, 300))
        start = round(float(rng.uniform(-5.0, 5.0)), int(rng.integers(0, 6)))
        stop = start + step * (count - 1) + float(rng.choice([0.0, step / 3]))
        return f"{name} = {{ start = {_text(start)}, stop = {_text(stop)}, step = {_text(step)} }}"
    if form == 1:   # {start, stop, num}
        num = int(rng.integers(100_000, 1_000_001) if long else rng.integers(1, 400))
        start = float(rng.uniform(-900.0, 0.0))
        stop = start if num == 1 else start + float(rng.uniform(1e-6, 900.0))
        return f"{name} = {{ start = {_text(start)}, stop = {_text(stop)}, num = {num} }}"
    # {values}: sorted distinct floats, odd ones among them
    n = int(rng.integers(2_000, 20_000) if long else rng.integers(1, 60))
    values = np.concatenate([rng.uniform(-1e3, 1e3, n), rng.choice(ODD_FLOATS, min(n, 5), replace=False)])
    values = np.unique(np.where(values == 0.0, 0.0, values))   # -0.0 and 0.0 are one value
    if rng.integers(0, 2):
        values = values[values >= 0.0]
        values[0] = -0.0 if values.size and values[0] == 0.0 else values[0]
    listed = ", ".join(_text(v) for v in values)
    return f"{name} = [{listed}]" if rng.integers(0, 2) else f"{name} = {{ values = [{listed}] }}"


def random_job(seed: int, long: bool = False) -> str:
    rng = np.random.default_rng(seed)
    names = list(rng.permutation(["A_h", "A_v", "Phi_h"])[:int(rng.integers(1, 3))])
    grid = "\n".join(_axis(rng, name, long and i == 0) for i, name in enumerate(names))
    parameters = ["Omega = " + _text(rng.choice([15.708, 0.001, 9999.999999999998, 3.0000000000000004]))]
    for name in ("A_h", "A_v", "Phi_h", "Phi_v"):
        if name not in names and rng.integers(0, 2):
            parameters.append(f"{name} = {_text(rng.choice(ODD_FLOATS + (2.5, -0.0)))}")
    if "A_h" not in names and not any(p.startswith("A_h") for p in parameters):
        parameters.append("A_h = 2.0")
    if rng.integers(0, 2):
        parameters.append(f"e = {_text(rng.choice([0.912, 1.0, 0.0, 0.5000000000000001]))}")
    settings = [f"transient = {_text(rng.choice([30.0, 100.0, 0.1]))}", f"window = {_text(rng.choice([10.0, 50.0]))}"]
    if rng.integers(0, 2):
        settings.append(f"rtol = {_text(rng.choice([1e-09, 1e-12, 1e-15, 0.000123]))}")
    if rng.integers(0, 2):
        settings.append(f"candidate_tol = {_text(rng.choice([1e-05, 1e-300, 5e-324, 1e16]))}")
    if rng.integers(0, 2):
        settings.append(f"max_steps = {int(rng.choice([10, 10 ** 12]))}")
    block = "[block]\npsi = " + _text(rng.choice([0.245, 0.24497866312686414, 1e-05])) if rng.integers(0, 2) \
        else "[block]\nB = 1.0\nH = 4.0"
    robustness = ""
    if rng.integers(0, 2):
        low = float(rng.uniform(-0.5, 0.0))
        robustness = (f"[robustness]\nstarts = {int(rng.integers(1, 6))}\ntheta0 = [{_text(low)}, {_text(-low)}]\n"
                      f"dtheta0 = [-0.5, {_text(rng.choice([0.5, 1e-300, 0.1]))}]\nseed = {int(rng.integers(0, 99))}\n")
    return HEAD.format(block=block, parameters="\n".join(parameters), grid=grid, settings="\n".join(settings),
                       strobe=int(rng.integers(0, 5)), robustness=robustness)


def corpus() -> dict[str, str]:
    """label -> the job's TOML text."""
    jobs = {}
    for folder in ("jobs", "rocksweep/jobs"):
        for path in sorted((ROOT / folder).glob("*.toml")):
            jobs[f"{folder}/{path.name}"] = path.read_text(encoding="utf-8")
    sys.path.insert(0, str(ROOT / "tests"))
    import sweep_jobs

    for name in ("TINY", "SLOW", "TINY_BASINS"):
        jobs[f"tests/sweep_jobs.py:{name}"] = getattr(sweep_jobs, name)
    jobs["a 10^6-long linspace"] = HEAD.format(block="[block]\npsi = 0.245", parameters="Omega = 15.708\nA_v = 0.0",
                                               grid="A_h = { start = 0.0, stop = 1.0, num = 1000000 }", settings="",
                                               strobe=0, robustness="")
    jobs["a 10^6-long range"] = HEAD.format(block="[block]\npsi = 0.245", parameters="Omega = 15.708\nA_v = 0.0",
                                            grid="A_h = { start = -500.0, stop = 500.0, step = 0.001 }", settings="",
                                            strobe=0, robustness="")
    for seed in range(150):
        jobs[f"random job {seed}"] = random_job(seed)
    for seed in range(1000, 1012):
        jobs[f"random job {seed} with a long axis"] = random_job(seed, long=True)
    return jobs


def fingerprints() -> dict[str, dict[str, str]]:
    """label -> the sha256 of its text and the fingerprint the rocksweep on the path gives it (or
    its JobError: a random job may break a rule, and must keep breaking it)."""
    from rocksweep.jobspec import JobError, parse_job

    out = {}
    for label, text in corpus().items():
        try:
            value = parse_job(text, source=label).fingerprint()
        except JobError as err:
            value = f"JobError: {err}"
        out[label] = {"text_sha256": hashlib.sha256(text.encode()).hexdigest(), "fingerprint": value}
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", type=Path, required=True, metavar="JSON")
    args = parser.parse_args()
    args.record.write_text(json.dumps(fingerprints(), indent=1, sort_keys=True) + "\n")
    print(f"written: {args.record}")
