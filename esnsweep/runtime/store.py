"""Crash-safe, resumable parquet results: one folder per sweep, one part file per chunk,
any number of writers (shard processes on one machine or on several sharing a file system).

A results folder holds its parts and nothing else, so every dataset reader given the folder
(``pandas.read_parquet(folder)``, ``pyarrow.parquet.read_table``, ``polars.read_parquet``,
DuckDB's ``read_parquet('folder/**/*.parquet')``) returns exactly one row per network, at
every instant. Everything else lives in the folder's *record*, the sibling folder of the
same name with ``.esnsweep`` appended::

    results/demo/
        part-0000000-0002047.parquet   rows of network ids 0..2047 (first-last id of the chunk)
        part-0000003-0006003-s3of1000.parquet  ... written by a job of shard=3/1000
    results/demo.esnsweep/
        sweep.json                     sweep identity and header; created once, never updated
        index/<host>-<pid>-<token>[-s3of1000].json  one per writing process: its parts
                                       (rows, sha256), runs
        tmp/                           parts being written (renamed into the folder when done)
        cache/                         the report's expensive sections (posture replays, ...)
        optuna.sqlite3                 a search's default Optuna storage
        .hydra/                        Hydra's record of a single run (config, overrides, log)

Every file is written by one process only, atomically (temporary file, fsync, rename;
``sweep.json`` by an exclusive hard link), so no lock is needed -- network file systems may
not honour ``fcntl`` locks. The index is the union of the ``index`` files, merged on read.

The parts are the truth: each part carries the sweep identity and its provenance in its
parquet metadata, so a part missing from the index (a crash between rename and index
update, a deleted record) is verified by reading it and recorded again (with a line saying
so), and a folder whose record is gone is recognised from its parts. On resume each indexed
part is checked against its checksum; a corrupt or truncated part is reported, removed and
recomputed. Folders of the earlier layouts (``_sweep.json``, ``_index/``, ``.hydra/``,
``.esnsweep-cache/``, ``_optuna.sqlite3`` or one ``_manifest.json`` inside the folder) are
read as they are and migrated into the record when a sweep next writes to them.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import re
import shutil
import socket
import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

RECORD_SUFFIX = ".esnsweep"
# Inside the record (record_dir):
SWEEP_FILE = "sweep.json"
INDEX_DIR = "index"
TMP_DIR = "tmp"
REPORT_CACHE = "cache"  # the report's cached sections (esnsweep.report.render)
SEARCH_STORAGE = "optuna.journal"  # a search's default Optuna storage (esnsweep.runtime.search)
LEGACY_SEARCH_STORAGE = "optuna.sqlite3"  # ... before the journal, still opened where it exists
HYDRA_RECORD = ".hydra"
# The earlier layouts' names inside the results folder -> their place in the record.
LEGACY_SWEEP_FILE = "_sweep.json"
LEGACY_INDEX_DIR = "_index"
LEGACY_MANIFEST = "_manifest.json"
LEGACY_LOCK = "_lock"
LEGACY_NAMES = {LEGACY_SWEEP_FILE: SWEEP_FILE, LEGACY_INDEX_DIR: INDEX_DIR,
                LEGACY_MANIFEST: "manifest.json", ".esnsweep-cache": REPORT_CACHE,
                "_optuna.sqlite3": LEGACY_SEARCH_STORAGE,
                "_optuna.sqlite3-wal": LEGACY_SEARCH_STORAGE + "-wal",
                "_optuna.sqlite3-shm": LEGACY_SEARCH_STORAGE + "-shm", HYDRA_RECORD: HYDRA_RECORD}
FORMAT_VERSION = 3


def record_dir(folder) -> Path:
    """The record of results folder ``folder``: its sibling ``<name>.esnsweep``."""
    folder = Path(folder)
    if folder.name in ("", ".", ".."):
        folder = folder.resolve()
    return folder.parent / (folder.name + RECORD_SUFFIX)


def cache_dir_of(folder) -> Path:
    """Where the report keeps its expensive sections of results folder ``folder``."""
    return record_dir(folder) / REPORT_CACHE


class StoreError(RuntimeError):
    """A results-folder problem the user must resolve; the message is one line."""


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


HOST = socket.gethostname().replace("-", "_") or "host"


def _tmp_path(path: Path, tmp_dir: Path | None = None) -> Path:
    # Host and pid name the writer: only a dead writer's leftovers on this host are removed.
    return (tmp_dir or path.parent) / f".tmp-{HOST}-{os.getpid()}-{path.name}"


def atomic_write(path: Path, write, tmp_dir: Path | None = None) -> None:
    """Create ``path`` atomically: ``write(file)`` into a temporary (in ``tmp_dir``, on the
    same file system, else beside ``path``), flush, fsync, rename, fsync the folder. On any
    error the temporary is removed and nothing of ``path`` changes."""
    tmp = _tmp_path(path, tmp_dir)
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def atomic_write_bytes(path: Path, data: bytes, tmp_dir: Path | None = None) -> None:
    atomic_write(path, lambda f: f.write(data), tmp_dir)


def _create_once(path: Path, data: bytes) -> bool:
    """Write ``path`` only if it does not exist (atomically, exclusively: a hard link of a
    complete temporary). Returns whether this call created it."""
    tmp = _tmp_path(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        try:
            os.link(tmp, path)
        except FileExistsError:
            return False
        _fsync_dir(path.parent)
        return True
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def shard_tag(shard: tuple[int, int]) -> str:
    """``-s3of1000`` for a writer of shard 3/1000 (its network ids are 3 modulo 1000), ``""``
    for an unsharded one: part and index file names carry it, so a shard job's scan opens
    only the files that may hold its networks (a 1,000-shard folder's scan per job would
    otherwise read every earlier job's parts: quadratic in the shards)."""
    i, n = shard
    return f"-s{i}of{n}" if n > 1 else ""


_TAG = re.compile(r"-s(\d+)of(\d+)\.(?:parquet|json)$")


def shard_of(name: str) -> tuple[int, int]:
    """The writer's shard a part or index file name carries; (0, 1) for untagged names
    (unsharded writers, and folders written before the tags)."""
    m = _TAG.search(name)
    return (int(m.group(1)), int(m.group(2))) if m else (0, 1)


def may_hold(name: str, shard: tuple[int, int]) -> bool:
    """Whether the file ``name`` may hold networks of ``shard``: ids ``j`` mod ``m`` (the
    name's) and ``i`` mod ``n`` meet exactly when ``i = j`` modulo gcd(m, n)."""
    (j, m), (i, n) = shard_of(name), shard
    return (j - i) % math.gcd(m, n) == 0


def part_name(first_id: int, last_id: int, shard: tuple[int, int] = (0, 1)) -> str:
    return f"part-{first_id:07d}-{last_id:07d}{shard_tag(shard)}.parquet"


def _io_error(e: OSError, what: str) -> StoreError:
    reason = "disk full" if e.errno == errno.ENOSPC else (e.strerror or type(e).__name__)
    return StoreError(f"cannot write {what}: {reason}; completed parts are intact, rerun to resume")


def _read_json(path: Path) -> dict | None:
    """A JSON file's content, or None if it is missing or unreadable (torn, corrupt)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) else None


def part_metadata(path: Path) -> dict | None:
    """The esnsweep metadata a part carries (identity, config, provenance), or None if the
    file is not a readable esnsweep part."""
    try:
        return _metadata_of(pq.read_schema(path))
    except (OSError, pa.ArrowException, ValueError, KeyError):
        return None


def _metadata_of(schema: pa.Schema) -> dict:
    meta = schema.metadata or {}
    return json.loads(meta[b"esnsweep"]) if b"esnsweep" in meta else {}


def _parts(folder: Path) -> list[Path]:
    return sorted(p for p in Path(folder).glob("*.parquet")
                  if not p.name.startswith((".", "_")))


def read_header(folder: Path) -> dict | None:
    """The sweep header of a results folder: its record's ``sweep.json``, or the earlier
    layouts' ``_sweep.json`` / ``_manifest.json`` inside the folder."""
    folder = Path(folder)
    for path in (record_dir(folder) / SWEEP_FILE, folder / LEGACY_SWEEP_FILE,
                 record_dir(folder) / LEGACY_NAMES[LEGACY_MANIFEST]):
        header = _read_json(path)
        if header and header.get("identity"):
            return header
    legacy = _read_json(folder / LEGACY_MANIFEST)
    if legacy and legacy.get("identity"):
        return {k: v for k, v in legacy.items() if k not in ("parts", "runs")}
    return None


def _index_sources(folder: Path, shard: tuple[int, int] = (0, 1)) -> list[tuple[Path, dict | None]]:
    """Every index file of a folder (the record's, and an earlier layout's inside the
    folder) that may list parts of ``shard`` (all, for the whole sweep), oldest first, with
    its content (None: unreadable)."""
    folder = Path(folder)
    paths = []
    for d in (record_dir(folder) / INDEX_DIR, folder / LEGACY_INDEX_DIR):
        if d.is_dir():
            paths += [p for p in d.glob("*.json") if may_hold(p.name, shard)]
    for manifest in (folder / LEGACY_MANIFEST, record_dir(folder) / LEGACY_NAMES[LEGACY_MANIFEST]):
        if manifest.is_file():
            paths.append(manifest)

    def mtime(p):
        try:
            return p.stat().st_mtime
        except OSError:
            return 0.0

    return [(p, _read_json(p)) for p in sorted(paths, key=mtime)]


def folder_identity(folder: Path) -> tuple[str | None, str]:
    """The sweep identity a results folder holds and where it was read from: its header
    (record or earlier layout), or the first readable part. ``(None, "empty")`` for a
    folder without esnsweep results; ``(None, "foreign")`` for parquet files that are not
    esnsweep parts."""
    folder = Path(folder)
    parts = _parts(folder) if folder.is_dir() else []
    header = read_header(folder)
    if header and (parts or not folder.is_dir()):
        return header["identity"], SWEEP_FILE
    foreign = False
    for p in parts:
        meta = part_metadata(p)
        if meta and meta.get("identity"):
            return meta["identity"], p.name
        foreign = foreign or meta == {}
    if header and not foreign:
        return header["identity"], SWEEP_FILE
    return None, "foreign" if foreign else "empty"


def check_folder(folder: Path, identity: str, overwrite: bool) -> None:
    """Refuse (StoreError, one line) a results folder that cannot take this sweep; reads only.

    A record whose folder holds no part (the folder deleted by hand, a run killed before
    its first part) binds nothing: the sweep starts afresh there."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise StoreError(f"output_dir={str(folder)!r} is a file; give a folder")
    if overwrite or not folder.is_dir():
        return
    others = sorted(p.name for p in folder.iterdir()
                    if not p.name.endswith(".parquet") and p.name not in LEGACY_NAMES
                    and p.name != LEGACY_LOCK and not p.name.startswith(".tmp-"))
    held, source = folder_identity(folder)
    if held is None and source == "foreign":
        raise StoreError(f"output_dir={str(folder)!r} holds parquet files that are not esnsweep "
                         f"results; use another output_dir or overwrite=true to replace them")
    if held is None and others:
        raise StoreError(f"output_dir={str(folder)!r} holds files that are not esnsweep results "
                         f"({', '.join(others[:3])}{', ...' if len(others) > 3 else ''}); a "
                         f"results folder holds only its parts: use another output_dir")
    if held is not None and held != identity and _parts(folder):
        header = read_header(folder) or {}
        name = header.get("sweep_name")
        raise StoreError(
            f"output_dir={str(folder)!r} holds another sweep ({name!r}, identity {held}); "
            f"use another output_dir or overwrite=true to replace it")


def migrate(folder: Path, log=print) -> bool:
    """Move an earlier layout's files (header, index, Hydra record, report cache, search
    storage) from inside the results folder into its record, so the folder holds only its
    parts; says so in one line. Returns whether anything moved."""
    folder = Path(folder)
    if not folder.is_dir():
        return False
    found = [name for name in LEGACY_NAMES if (folder / name).exists()]
    if not found:
        return False
    record = record_dir(folder)
    record.mkdir(parents=True, exist_ok=True)
    for name in found:
        src, dst = folder / name, record / LEGACY_NAMES[name]
        if dst.exists() and name == LEGACY_INDEX_DIR:
            dst.mkdir(exist_ok=True)
            for p in src.iterdir():
                os.replace(p, dst / p.name)
            shutil.rmtree(src, ignore_errors=True)
            continue
        if dst.exists():  # a record of this run (Hydra's) is there already: keep both
            dst = record / f"{dst.name}-before-migration"
            if dst.exists():
                shutil.rmtree(dst, ignore_errors=True) if dst.is_dir() else dst.unlink()
        os.replace(src, dst)
    with contextlib.suppress(FileNotFoundError):
        (folder / LEGACY_LOCK).unlink()
    log(f"esnsweep: {folder}: moved {', '.join(found)} into {record} (a results folder now "
        f"holds only its parts)")
    return True


def clear_folder(folder: Path) -> None:
    """Remove a folder's esnsweep results (parts, header, index, temporaries, caches, the
    default search storage); other files (Hydra's record, a user's notes) stay."""
    folder = Path(folder)
    record = record_dir(folder)
    for d in (folder, record):
        if not d.is_dir():
            continue
        for p in d.iterdir():
            if p.name.endswith(".parquet") or p.name.startswith(".tmp-") \
                    or p.name in (SWEEP_FILE, LEGACY_LOCK) \
                    or p.name.startswith((SEARCH_STORAGE, LEGACY_SEARCH_STORAGE, "_optuna.sqlite3")) \
                    or (p.name in LEGACY_NAMES and p.name != HYDRA_RECORD and p.is_file()):
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
            elif p.name in (INDEX_DIR, TMP_DIR, REPORT_CACHE, LEGACY_INDEX_DIR,
                            ".esnsweep-cache") and p.is_dir():
                shutil.rmtree(p, ignore_errors=True)


def read_index(folder: Path) -> dict:
    """The folder's merged index (no checksums verified): ``{"parts": {name: entry},
    "runs": [...], "rows": N, "total_networks": T, "complete": bool, ...header}``. Only parts
    that exist are listed, each once; ``rows`` counts their rows."""
    folder = Path(folder)
    header = read_header(folder) or {}
    on_disk = {p.name for p in _parts(folder)} if folder.is_dir() else set()
    parts: dict = {}
    runs: list = []
    kinds: set = set()
    for _, src in _index_sources(folder):
        for name, entry in ((src or {}).get("parts") or {}).items():
            if name in on_disk:
                parts[name] = entry  # a later writer's entry (a recomputed part) wins
                if (src or {}).get("compute_kind"):
                    kinds.add(src["compute_kind"])
        runs += list((src or {}).get("runs") or [])
    runs.sort(key=lambda r: r.get("finished_unix", 0))
    rows = sum(int(e.get("rows", 0)) for e in parts.values())
    total = header.get("total_networks")
    return {**header, "parts": parts, "runs": runs, "rows": rows,
            "compute_kinds": sorted(kinds),
            "complete": total is not None and rows == total and len(parts) == len(on_disk)}


# Fault injection for the crash-safety tests: ESNSWEEP_FAULT="KILL@2" makes the process
# that writes its 2nd part of a folder send itself SIGKILL right after it (INT, TERM alike;
# "INT@1:parent" signals its parent instead, as a terminal's Ctrl-C reaches the parent of a
# sweep's workers). It fires once per results folder (the first process to get there), so a
# test kills a run at a state it chose, not at a time. Unset in normal use.
FAULT_ENV = "ESNSWEEP_FAULT"


def _fault(record: Path, written: int) -> None:
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    import signal

    name, _, rest = spec.partition("@")
    count, _, target = rest.partition(":")
    if written != int(count):
        return
    try:
        os.close(os.open(record / TMP_DIR / "fault-fired", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return
    os.kill(os.getppid() if target == "parent" else os.getpid(), getattr(signal, f"SIG{name}"))


class ResultStore:
    """A results folder for one sweep identity, opened by one writing process."""

    def __init__(self, folder: Path, identity: str, header: dict,
                 shard: tuple[int, int] = (0, 1), compute_kind: str | None = None):
        self.folder = Path(folder)
        self.record = record_dir(self.folder)
        self.identity = identity
        self.header = header
        self.shard = shard  # this writer's (index, count): the networks it computes
        self.writer = f"{HOST}-{os.getpid()}-{uuid.uuid4().hex[:8]}{shard_tag(shard)}"
        # The kind of device its rows are computed on (provenance.compute_kind): bits hold
        # within one kind.
        self._own = {"writer": self.writer, "compute_kind": compute_kind, "parts": {},
                     "runs": []}
        self.reindexed: list[str] = []  # parts this writer found unindexed and recorded
        self.written = 0  # parts this writer wrote

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def open(cls, folder: Path, identity: str, header: dict, overwrite: bool = False,
             log=print, shard: tuple[int, int] = (0, 1), compute_kind: str | None = None):
        """Create or reopen a results folder and its record (migrating an earlier layout)
        for a writer of ``shard`` computing on ``compute_kind``; refuse one that holds another
        sweep (unless ``overwrite``: then its results are removed first)."""
        folder = Path(folder)
        check_folder(folder, identity, overwrite)
        record = record_dir(folder)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            migrate(folder, log)
            for d in (record, record / INDEX_DIR, record / TMP_DIR):
                d.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StoreError(
                f"output_dir={str(folder)!r} cannot be created: {e.strerror}") from None
        if overwrite:
            clear_folder(folder)
            (record / INDEX_DIR).mkdir(exist_ok=True)
            (record / TMP_DIR).mkdir(exist_ok=True)
        store = cls(folder, identity, header, shard, compute_kind)
        data = json.dumps({"format": FORMAT_VERSION, "identity": identity, **header},
                          indent=1, sort_keys=True, default=str).encode()
        try:
            if not _create_once(record / SWEEP_FILE, data):
                held = (_read_json(record / SWEEP_FILE) or {}).get("identity")
                if held != identity and not _parts(folder):
                    # a stale record (its folder emptied): this sweep's header replaces it
                    atomic_write_bytes(record / SWEEP_FILE, data, record / TMP_DIR)
                else:
                    check_folder(folder, identity, False)  # another sweep won a race
        except OSError as e:
            raise _io_error(e, "the sweep header") from None
        return store

    # -- this writer's index -----------------------------------------------------------------
    def _write_own(self) -> None:
        index_dir = self.record / INDEX_DIR
        data = json.dumps(self._own, indent=1, sort_keys=True, default=str).encode()
        try:
            index_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(index_dir / f"{self.writer}.json", data, self._tmp_dir())
        except OSError as e:
            raise _io_error(e, "the part index") from None

    def _tmp_dir(self) -> Path:
        d = self.record / TMP_DIR
        d.mkdir(parents=True, exist_ok=True)
        return d

    def _record(self, path: Path, rows: int, sha: str | None = None) -> None:
        self._own["parts"][path.name] = {"rows": rows, "sha256": sha or _sha256(path)}
        self._write_own()

    def record_run(self, summary: dict) -> None:
        """Keep a run's summary (timings, device, shard) in this writer's index."""
        self._own["runs"].append(summary)
        self._write_own()

    def index(self) -> dict:
        return read_index(self.folder)

    # -- parts -----------------------------------------------------------------------------
    def scan(self, log=print) -> dict[str, set[int]]:
        """Valid parts on disk that may hold this writer's shard's networks (every part,
        unsharded) -> their network ids. Removes stale temporaries and corrupt parts;
        records valid parts that no index lists (the parts are the truth), saying in one
        line how many. Reads only the index files and parts whose names may hold the
        shard's networks, so a shard job's scan costs its own parts, not the folder's.
        Parts computed on another kind of CPU are said in one line: their last bits differ
        from what this machine computes (docs/reliability.md)."""
        known: dict[str, list[dict]] = {}
        other_kinds: set = set()
        for path, src in _index_sources(self.folder, self.shard):
            if src is None:
                log(f"esnsweep: {path} is unreadable; its parts are verified from their "
                    f"metadata and indexed again")
            for name, entry in ((src or {}).get("parts") or {}).items():
                known.setdefault(name, []).append(entry)
            kind = (src or {}).get("compute_kind")
            if kind and self._own["compute_kind"] and kind != self._own["compute_kind"] \
                    and (src or {}).get("parts"):
                other_kinds.add(kind)
        if other_kinds:
            log(f"esnsweep: note: {self.folder} holds parts computed on another kind of device "
                f"({', '.join(sorted(other_kinds))}; this one is {self._own['compute_kind']}): "
                f"rows agree to rounding, not bit for bit, with those this machine computes")
        for d in (self.record / TMP_DIR, self.folder):
            if d.is_dir():
                for p in d.iterdir():
                    if p.name.startswith(".tmp-"):
                        self._remove_if_stale(p)
        valid: dict[str, set[int]] = {}
        reindexed = []
        for p in _parts(self.folder):
            if not may_hold(p.name, self.shard):
                continue
            ids = self._check_part(p, known.get(p.name, []))
            if ids is None:
                log(f"esnsweep: part {p.name} is corrupt or truncated; recomputing it")
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
                continue
            if not known.get(p.name):
                reindexed.append(p.name)
            valid[p.name] = ids
        if reindexed:
            self._write_own()
            self.reindexed += reindexed
            rows = sum(len(valid[n]) for n in reindexed)
            log(f"esnsweep: {self.folder}: {len(reindexed)} part(s) ({rows:,} networks) were "
                f"missing from the index; verified from their metadata and indexed again")
        return valid

    @staticmethod
    def _remove_if_stale(p: Path) -> None:
        """A temporary of a process that died mid-write; a live writer's (another shard, or
        another host's) is left alone."""
        parts = p.name.split("-")
        if len(parts) >= 4 and parts[1] == HOST and parts[2].isdigit() \
                and not _pid_alive(int(parts[2])):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()

    def _check_part(self, path: Path, entries: list[dict]):
        """The network ids of a valid part (None: corrupt, truncated, or another sweep's).
        The file is read once: its bytes are hashed and its ids read from them (a
        4,000-part folder's scan took 10.5 s reading each file twice, 6.3 s of it in
        pyarrow's dataset machinery)."""
        try:
            data = path.read_bytes()
            sha = hashlib.sha256(data).hexdigest()
            if entries:
                entry = next((e for e in entries if e.get("sha256") == sha), None)
                if entry is None:
                    return None
            part = pq.ParquetFile(pa.BufferReader(data))
            if not entries:
                meta = _metadata_of(part.schema_arrow)
                if not meta or meta.get("identity") != self.identity:
                    return None
            ids = set(part.read(columns=["network_id"]).column("network_id").to_pylist())
            if entries and len(ids) != entry.get("rows"):
                return None
            if not entries:
                self._own["parts"][path.name] = {"rows": len(ids), "sha256": sha}
            return ids
        except (OSError, pa.ArrowException, ValueError):
            return None

    def write_part(self, df: pd.DataFrame, metadata: dict) -> Path:
        """Write one chunk's rows atomically (a temporary in the record, renamed into the
        folder) and record it in this writer's index."""
        ids = df["network_id"]
        name = part_name(int(ids.min()), int(ids.max()), self.shard)
        path = self.folder / name
        table = pa.Table.from_pandas(df, preserve_index=False)
        meta = dict(table.schema.metadata or {})
        meta[b"esnsweep"] = json.dumps({**metadata, "identity": self.identity}, sort_keys=True,
                                       default=str).encode()
        table = table.replace_schema_metadata(meta)
        try:
            atomic_write(path, lambda f: pq.write_table(table, f, compression="zstd"),
                         self._tmp_dir())
        except OSError as e:
            raise _io_error(e, f"part {name}") from None
        self._record(path, len(df))
        self.written += 1
        _fault(self.record, self.written)
        return path


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def result_files(path) -> list[Path]:
    """The esnsweep part files of a results folder (or the one part file ``path``), each
    checked to be a readable esnsweep part: FileNotFoundError for a missing path or a folder
    without parts, StoreError (one line, naming the file) for a file that is not parquet,
    is truncated, or holds another tool's rows."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"results path {str(path)!r} does not exist")
    if path.is_file():
        files = [path]
    else:
        files = sorted(path.glob("part-*.parquet"))
        if not files:
            other = sorted(p.name for p in path.glob("*.parquet"))
            what = (f"its parquet files ({', '.join(other[:3])}) are not esnsweep parts"
                    if other else "it holds no esnsweep parquet parts")
            record = record_dir(path)
            hint = (f"; {record} is its record, the results are in {path}"
                    if path.name.endswith(RECORD_SUFFIX) else "")
            raise FileNotFoundError(f"results path {str(path)!r}: {what}{hint}")
    for f in files:
        meta = part_metadata(f)
        if meta is None:
            raise StoreError(f"{f} is not a readable parquet file (truncated, or another "
                             f"format); a results folder holds esnsweep parts: rerun the "
                             f"sweep's command to recompute a damaged part")
        if not meta.get("identity"):
            raise StoreError(f"{f} is a parquet file but not esnsweep results (no esnsweep "
                             f"metadata); give a results folder that esnsweep wrote")
    return files


def _files(path) -> list[Path]:
    """``result_files(path)``, or ``path`` itself where it is such a list already (a reader
    making several passes checks the parts once)."""
    return list(path) if isinstance(path, list) else result_files(path)


def load_results(path, columns=None) -> pd.DataFrame:
    """All result rows of a results folder (or one part file, or :func:`result_files`' list),
    sorted by ``network_id`` (``columns``: only these). Errors as :func:`result_files`."""
    frames = []
    for f in _files(path):
        try:
            frames.append(pq.ParquetFile(f).read(columns=columns).to_pandas())
        except (OSError, pa.ArrowException, ValueError) as e:
            reason = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise StoreError(f"{f} cannot be read ({reason}); rerun the sweep's command to "
                             f"recompute a damaged part") from None
    df = pd.concat(frames, ignore_index=True)
    if "network_id" not in df.columns:
        return df.reset_index(drop=True)
    return df.sort_values("network_id", kind="stable").reset_index(drop=True)


def column_names(path) -> list[str]:
    """The columns of a results folder's rows (its first part's schema; no rows read)."""
    return list(pq.read_schema(_files(path)[0]).names)


def first_rows(path, n: int = 1) -> pd.DataFrame:
    """The first ``n`` rows (every column) of a results folder's first part: what a reader
    needs of the columns every row shares (the task, its config)."""
    return pq.ParquetFile(_files(path)[0]).read_row_group(0).slice(0, n).to_pandas()


_RANGE = re.compile(r"^part-(\d+)-(\d+)")


def rows_of(path, network_ids, columns=None) -> pd.DataFrame:
    """The rows of the networks ``network_ids`` (every column, or ``columns`` and
    ``network_id``), sorted by ``network_id``: only the parts whose id range (in their
    names) may hold them are opened, and only their matching rows are kept, so a few rows of
    a 6-million-row folder cost their parts, not the folder."""
    wanted = np.unique(np.asarray([int(i) for i in network_ids], dtype=np.int64))
    if columns is not None:
        columns = list(dict.fromkeys(["network_id", *columns]))
    frames = []
    files = _files(path)
    for f in files:
        m = _RANGE.match(f.name)
        if m:  # ids lo..hi that are j modulo n (the writer's shard j/n)
            lo, hi = int(m.group(1)), int(m.group(2))
            j, n = shard_of(f.name)
            near = wanted[np.searchsorted(wanted, lo) : np.searchsorted(wanted, hi, "right")]
            if not np.any((near - j) % n == 0):
                continue
        part = pq.ParquetFile(f)
        ids = part.read(columns=["network_id"]).column(0).to_numpy()
        at = np.minimum(np.searchsorted(wanted, ids), len(wanted) - 1)
        keep = wanted[at] == ids if len(wanted) else np.zeros(len(ids), bool)
        if keep.any():
            names = part.schema_arrow.names
            own = None if columns is None else [c for c in columns if c in names]
            frames.append(part.read(columns=own).filter(pa.array(keep)).to_pandas())
    if not frames:
        empty = first_rows(files, 0)
        return empty if columns is None else empty[[c for c in columns if c in empty]]
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values("network_id", kind="stable").reset_index(drop=True)


def _part_values(column: pa.ChunkedArray, strings: dict) -> np.ndarray:
    """One part's column as a NumPy array; text as Python strings, each value one object
    shared by every row and part that holds it (``strings``: the column's values so far)."""
    if pa.types.is_dictionary(column.type):
        pieces = []
        for chunk in column.chunks:
            words = np.empty(len(chunk.dictionary) + 1, dtype=object)  # the last: a null
            words[:-1] = [strings.setdefault(w, w) for w in chunk.dictionary.to_pylist()]
            pieces.append(words[chunk.indices.fill_null(-1).to_numpy(zero_copy_only=False)])
        return np.concatenate(pieces) if pieces else np.empty(0, dtype=object)
    return column.to_pandas().to_numpy()


def read_columns(paths: list, columns, source: str | None = None) -> pd.DataFrame:
    """``columns`` (and ``network_id``; those the rows have, missing values NaN) of every
    row of the results folders ``paths`` (each a path or :func:`result_files`' list), sorted by folder
    and ``network_id``, in about the memory the values take: one part at a time is read
    into arrays of every row, text as Python strings shared by the rows of the same value
    (8 bytes a row, however long the text: a row's ``task_config`` is about 250 bytes), then
    each column put in order. ``source``: a column of that name holding each row's folder
    (its position in ``paths``). What a report of 6 million rows reads (docs/at-scale.md:
    19 columns of 6.2 million rows in 1.2 GB, where every column took 15.7 GB)."""
    wanted = list(dict.fromkeys(["network_id", *columns]))
    folders = [_files(p) for p in paths]
    # Arrays of every row, allocated once: joining per-part arrays instead peaked at twice
    # the table (2.3 GB against 1.2 GB for 6.2 million rows; the parts' small arrays stay in
    # the allocator's free lists).
    total = sum(pq.ParquetFile(f).metadata.num_rows for files in folders for f in files)
    out: dict[str, np.ndarray] = {}
    strings: dict[str, dict] = {c: {} for c in wanted}
    seen: set[str] = set()  # the columns some part has (the others are left out)
    at = 0
    for k, files in enumerate(folders):
        schema = pq.read_schema(files[0])
        text = [f.name for f in schema if f.name in wanted
                and (pa.types.is_string(f.type) or pa.types.is_large_string(f.type))]
        for f in files:
            part = pq.ParquetFile(f, read_dictionary=text)
            names = part.schema_arrow.names
            table = part.read(columns=[c for c in wanted if c in names])
            n = len(table)
            seen.update(table.column_names)
            for name in wanted:
                values = (_part_values(table.column(name), strings[name])
                          if name in table.column_names else np.full(n, np.nan))
                have = out.get(name)
                if have is None:
                    have = out[name] = np.empty(total, dtype=values.dtype)
                elif not np.can_cast(values.dtype, have.dtype, "safe"):
                    kind = (np.result_type(values.dtype, have.dtype)
                            if values.dtype != object and have.dtype != object else object)
                    have = out[name] = have.astype(kind)  # e.g. a part whose ints hold a null
                have[at : at + n] = values
            if source is not None:
                out.setdefault(source, np.empty(total, dtype=np.int16))[at : at + n] = k
            at += n
    keys = (out["network_id"],) if source is None else (out["network_id"], out[source])
    order = np.lexsort(keys)
    if np.array_equal(order, np.arange(total)):
        order = None  # already in order (an unsharded folder's parts)
    frame = {}
    for name in [c for c in out if c in seen or c == source]:
        values = out.pop(name)
        # dtype=object kept: pandas would otherwise copy text into its own string type.
        frame[name] = pd.Series(values if order is None else values[order], copy=False,
                                dtype=object if values.dtype == object else None)
        del values
    return pd.DataFrame(frame, copy=False)


def read_provenance(path) -> dict:
    """The esnsweep metadata of the first part of a results folder, plus its merged index
    (``"manifest"``)."""
    path = Path(path)
    files = [path] if path.is_file() else sorted(path.glob("part-*.parquet"))
    out: dict = {}
    if files:
        out = part_metadata(files[0]) or {}
    folder = path if path.is_dir() else path.parent
    out["manifest"] = read_index(folder)
    return out
