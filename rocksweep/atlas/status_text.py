"""The status text of an atlas's cells, and the table that keeps a failed cell's free text.

A cell's status is stored as its code (``status_code``); its text is a function of its record
(``rocksweep.status.cell_status``), except a failed cell's, an exception's message, which the
atlas keeps in a table of distinct messages (``FAILURE_TABLE``, rows of ``FAILURE_LENGTH`` bytes)
that the cell's ``failure`` field points into. The writer (``rocksweep.atlas.writer``) fills the
table, the reader (``rocksweep.atlas.reader``) reads it: both use this module.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from rocksweep.atlas.errors import AtlasError
from rocksweep.regimes import REGIMES
from rocksweep.status import EARLY_STOP_STATUSES, NOT_COMPUTED_TEXT, STATUS_FIELDS, STATUS_MESSAGES, cell_status

FAILURE_LENGTH = 256         # bytes of UTF-8 kept of a failed cell's message
FAILURE_TABLE = "failure_message"
FAILURE_DIM = "failure_row"  # the rows of the failure table
MESSAGE_DIM = "message_length"
FIRST_ROW_ATTRIBUTE = "rocksweep_first_row"  # on `failure`: the table row its first row is (parts)
STATUS_LENGTH = 128          # atlas format 2: bytes of each cell's status text (read, never written)


def status_texts(columns: Mapping[str, np.ndarray], table: Sequence[str], failure: np.ndarray,
                 first_row: int = 0) -> list[str]:
    """The status text of every cell of ``columns`` (the record fields of ``STATUS_FIELDS`` and
    ``regime``, one array each, flat): "not computed", a failed cell's message (its ``failure``
    row of ``table``, counted from ``first_row``), or ``cell_status`` of its record."""
    regime = np.asarray(columns["regime"]).reshape(-1)
    codes = np.asarray(columns["status_code"]).reshape(-1).astype(np.intp)
    failure = np.asarray(failure).reshape(-1)
    lookup = np.array([NOT_COMPUTED_TEXT] + list(STATUS_MESSAGES), dtype=object)
    known = (codes >= 0) & (codes < len(STATUS_MESSAGES))
    out = np.where(known, lookup[np.where(known, codes + 1, 0)], None)
    for i in np.flatnonzero(np.isin(codes, EARLY_STOP_STATUSES) & (regime != REGIMES["not_computed"])):
        out[i] = cell_status({name: np.asarray(columns[name]).reshape(-1)[i] for name in STATUS_FIELDS
                              if name in columns})
    for i in np.flatnonzero(~known):
        out[i] = f"unknown status code {int(codes[i])}"
    failed = np.flatnonzero(regime == REGIMES["failed"])
    for i in failed:
        row = int(failure[i]) - first_row
        out[i] = table[row] if 0 <= row < len(table) and table[row] else "failed (no message kept)"
    out[regime == REGIMES["not_computed"]] = NOT_COMPUTED_TEXT
    return list(out)


def encode_status(messages: Sequence[str] | np.ndarray, length: int = FAILURE_LENGTH) -> np.ndarray:
    """Messages as an (n, length) char array, cut on a UTF-8 character boundary (an array that is
    already encoded is returned as it is)."""
    if isinstance(messages, np.ndarray) and messages.dtype == np.dtype("S1") and messages.ndim == 2:
        if messages.shape[1] != length:
            raise AtlasError(f"encoded status of {messages.shape[1]} bytes a cell, expected {length}")
        return messages
    raw = [message.encode("utf-8") for message in messages]
    fixed = np.array(raw, dtype=f"S{length}") if raw else np.zeros(0, dtype=f"S{length}")  # numpy cuts at length
    for i, text in enumerate(raw):
        if len(text) > length:  # cut on a character boundary, not inside one
            fixed[i] = text[:length].decode("utf-8", errors="ignore").encode("utf-8")
    return fixed.view("S1").reshape(len(raw), length)


def decode_status(encoded: np.ndarray) -> list[str]:
    """The text of an (n, length) char array of messages."""
    if not encoded.size:
        return [""] * int(np.prod(encoded.shape[:-1], dtype=np.int64))
    rows = np.ascontiguousarray(encoded).view(f"S{encoded.shape[-1]}").reshape(-1)
    return [row.decode("utf-8", errors="replace") for row in rows]
