"""A search's default Optuna storage: Optuna's journal file, written a round at a time.

Optuna's ``JournalFileBackend`` appends each operation as one JSON line under a lock file
and fsyncs it. That is two appends per trial (created RUNNING, then told), about 1 ms each
here: 4 s of a 2,048-trial search whose engine takes 2.5 s. Inside ``with
storage.round():`` this backend holds the appended lines instead. Reads inside the block
see them after the file's, so Optuna's in-memory replay numbers them as the file will. At
the block's end they are appended in one write and one fsync, under the journal's own lock
(the one Optuna's writers take).

The file stays Optuna's journal, line for line: ``optuna-dashboard`` and
``optuna.load_study`` read it, and a later run resumes from it. A round left in memory by a
kill is lost as a whole. That is what a kill between two per-trial appends loses too: the
search recomputes the trials that have no rows, and tells those that do.

Holding is safe only where this process is the file's one writer. Numbers (trial ids) are
given by the order of the lines. So if another process appended while a round was held,
the round is not written, and ``round()`` raises a one-line error. The default journal in
the results folder's record has one writer, the search. A journal named by
``search.storage`` may be shared, so it is written one operation at a time.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from typing import Any

import optuna
from optuna.storages.journal import (BaseJournalBackend, JournalFileBackend,
                                     JournalFileSymlinkLock)

from esnsweep.runtime.store import StoreError


class RoundBackend(BaseJournalBackend):
    """Optuna's journal file whose appends inside ``round()`` are written together."""

    def __init__(self, path: str):
        self.path = path
        self._lock = JournalFileSymlinkLock(path)  # the lock Optuna's file backend takes
        self._file = JournalFileBackend(path, lock_obj=self._lock)
        self._read = 0          # lines of the file read so far
        self._held: list[dict[str, Any]] | None = None

    def read_logs(self, log_number_from: int) -> Iterator[dict[str, Any]]:
        if self._held is not None:
            yield from self._held[log_number_from - self._read:]
            return
        for number, log in enumerate(self._file.read_logs(log_number_from), log_number_from):
            self._read = max(self._read, number + 1)
            yield log

    def append_logs(self, logs: list[dict[str, Any]]) -> None:
        if self._held is None:
            self._file.append_logs(logs)
        else:
            self._held.extend(logs)

    @contextlib.contextmanager
    def round(self) -> Iterator[None]:
        """Hold the appends of the block; write them in one append at its end (none if it
        raises: the round is lost as a kill would lose it)."""
        # The storage has read every line up to its last operation: the held lines follow
        # them. One appended by another process since then is found below, under the lock.
        self._held = []
        try:
            yield
            held = self._held
        finally:
            self._held = None
        if not held:
            return
        self._lock.acquire()
        try:
            if any(True for _ in self._file.read_logs(self._read)):
                raise StoreError(f"another process wrote to {self.path} while this search "
                                 f"held a round of it; one search at a time may write its "
                                 f"results folder's journal (this round was not written)")
            text = "".join(json.dumps(log, separators=(",", ":")) + "\n" for log in held)
            with open(self.path, "ab") as f:
                f.write(text.encode("utf-8"))
                f.flush()
                os.fsync(f.fileno())
        finally:
            self._lock.release()
        for _ in self.read_logs(self._read):  # past the round's lines: keeps the offsets
            pass


class RoundJournal(optuna.storages.JournalStorage):
    """``JournalStorage`` on a ``RoundBackend``: ``with storage.round(): ...``."""

    def __init__(self, path: str):
        self.rounds = RoundBackend(path)
        super().__init__(self.rounds)

    def round(self):
        return self.rounds.round()
