"""The fingerprint of a job, streamed from its axes' arrays, is the one every earlier atlas stores.

``tests/jobs_fingerprints.json`` was recorded with the parser of a65d2d6, whose axes were tuples of
Python floats and whose fingerprint was the sha256 of ``json.dumps(canonical, sort_keys=True,
allow_nan=True)`` (``tests/jobs_corpus.py`` says how): a fingerprint that changed would refuse to
resume every atlas made before."""
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from jobs_corpus import corpus
from rocksweep.jobspec import JSON_BLOCK, JobError, json_pieces, parse_job, stored_axis_values

RECORDED = json.loads((Path(__file__).resolve().parent / "jobs_fingerprints.json").read_text())
JOBS = corpus()


def test_the_corpus_is_the_one_recorded():
    assert set(JOBS) == set(RECORDED)
    for label, text in JOBS.items():
        assert hashlib.sha256(text.encode()).hexdigest() == RECORDED[label]["text_sha256"], label
    long = [label for label in JOBS if "long" in label or "10^6" in label]
    assert len(long) >= 12 and sum(not RECORDED[k]["fingerprint"].startswith("JobError") for k in long) >= 10


@pytest.mark.parametrize("label", sorted(JOBS))
def test_fingerprint_as_before(label):
    recorded = RECORDED[label]["fingerprint"]
    try:
        job = parse_job(JOBS[label], source=label)
    except JobError as err:   # a random job that broke a rule breaks it the same way
        assert f"JobError: {err}" == recorded
        return
    assert job.fingerprint() == recorded
    # and the pieces are the text json.dumps gives the canonical form with lists
    listed = {k: ({n: v.tolist() for n, v in value.items()} if k == "axes" else value)
              for k, value in job.canonical().items()}
    text = json.dumps(listed, sort_keys=True, allow_nan=True)
    assert "".join(job.canonical_pieces()) == text
    # the atlas's stored form gives the same values back
    stored = json.loads(job.stored_canonical_text())
    for axis in job.axes:
        assert np.array_equal(stored_axis_values(axis.name, stored["axes"][axis.name]), axis.values)
        assert stored_axis_values(axis.name, stored["axes"][axis.name]).tobytes() == axis.values.tobytes()


ODD = [0.0, -0.0, 5e-324, -5e-324, 1e-300, 2.2250738585072014e-308, 1e16, -1e16, 1e22, 1.7976931348623157e308,
       1e-05, 1.5e-07, 0.1, 1 / 3, 123456789012345.67, 1e15, 9007199254740993.0, math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("n", [0, 1, 3, JSON_BLOCK - 1, JSON_BLOCK, JSON_BLOCK + 1, 3 * JSON_BLOCK + 17])
def test_pieces_of_an_array_are_json_dumps_of_its_list(n):
    rng = np.random.default_rng(n)
    values = np.concatenate([np.array(ODD), rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)])
    values = values[:max(n, 1)] if n < len(ODD) else values
    tree = {"b": {"x": values, "a": [1, None, "é"], "c": {"z": -0.0, "y": math.nan}}, "a": values[::-1].copy()}
    expected = json.dumps({"b": {"x": values.tolist(), "a": [1, None, "é"], "c": {"z": -0.0, "y": math.nan}},
                           "a": values[::-1].tolist()}, sort_keys=True, allow_nan=True)
    assert "".join(json_pieces(tree)) == expected
