"""Crash-safe, resumable parquet results: one folder per sweep, one part file per chunk,
any number of writers (shard processes on one machine or on several sharing a file system).

Layout of a results folder::

    _sweep.json                      sweep identity and header; created once, never updated
    _index/<host>-<pid>-<token>.json one per writing process: its parts (rows, sha256) and runs
    part-0000000-0002047.parquet     rows of network ids 0..2047 (first-last id of the chunk)
    .hydra/                          Hydra's record of a single run (config, overrides, log)

Every file is written by one process only, atomically (temporary file in the same folder,
fsync, rename; ``_sweep.json`` by an exclusive hard link), so no lock is needed -- network
file systems may not honour ``fcntl`` locks. The index is the union of the ``_index`` files,
merged on read. Names starting with ``_`` or ``.`` are ignored by dataset readers, so
``pandas.read_parquet(folder)`` sees exactly the completed parts at every instant.

The parts are the truth: each part carries the sweep identity and its provenance in its
parquet metadata, so a part missing from the index (a crash between rename and index
update, a deleted ``_index``) is verified by reading it and recorded again, and a folder
whose ``_sweep.json`` is gone is recognised from its parts. On resume each indexed part is
checked against its checksum; a corrupt or truncated part is reported, removed and
recomputed. Folders of the previous layout (one ``_manifest.json``) are read as they are.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import socket
import uuid
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

SWEEP_FILE = "_sweep.json"
INDEX_DIR = "_index"
LEGACY_MANIFEST = "_manifest.json"
LEGACY_LOCK = "_lock"
FORMAT_VERSION = 2
# The report's cached sections (esnsweep.report.render.CACHE_DIR).
REPORT_CACHE = ".esnsweep-cache"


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


def _tmp_path(path: Path) -> Path:
    # Host and pid name the writer: only a dead writer's leftovers on this host are removed.
    return path.parent / f".tmp-{HOST}-{os.getpid()}-{path.name}"


def atomic_write(path: Path, write) -> None:
    """Create ``path`` atomically: ``write(file)`` into a temporary in the same folder, flush,
    fsync, rename, fsync the folder. On any error the temporary is removed and nothing of
    ``path`` changes."""
    tmp = _tmp_path(path)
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


def atomic_write_bytes(path: Path, data: bytes) -> None:
    atomic_write(path, lambda f: f.write(data))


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


def part_name(first_id: int, last_id: int) -> str:
    return f"part-{first_id:07d}-{last_id:07d}.parquet"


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
        meta = pq.read_schema(path).metadata or {}
        return json.loads(meta[b"esnsweep"]) if b"esnsweep" in meta else {}
    except (OSError, pa.ArrowException, ValueError, KeyError):
        return None


def _parts(folder: Path) -> list[Path]:
    return sorted(p for p in folder.glob("*.parquet") if not p.name.startswith((".", "_")))


def folder_identity(folder: Path) -> tuple[str | None, str]:
    """The sweep identity a results folder holds and where it was read from: ``_sweep.json``,
    the previous layout's manifest, or the first readable part. ``(None, "empty")`` for a
    folder without esnsweep results; ``(None, "foreign")`` for parquet files that are not
    esnsweep parts."""
    folder = Path(folder)
    header = _read_json(folder / SWEEP_FILE)
    if header and header.get("identity"):
        return header["identity"], SWEEP_FILE
    legacy = _read_json(folder / LEGACY_MANIFEST)
    if legacy and legacy.get("identity"):
        return legacy["identity"], LEGACY_MANIFEST
    foreign = False
    for p in _parts(folder):
        meta = part_metadata(p)
        if meta and meta.get("identity"):
            return meta["identity"], p.name
        foreign = foreign or meta == {}
    return None, "foreign" if foreign else "empty"


def check_folder(folder: Path, identity: str, overwrite: bool) -> None:
    """Refuse (StoreError, one line) a results folder that cannot take this sweep; reads only."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise StoreError(f"output_dir={str(folder)!r} is a file; give a folder")
    if overwrite or not folder.is_dir():
        return
    held, source = folder_identity(folder)
    if held is None and source == "foreign":
        raise StoreError(f"output_dir={str(folder)!r} holds parquet files that are not esnsweep "
                         f"results; use another output_dir or overwrite=true to replace them")
    if held is not None and held != identity:
        header = _read_json(folder / SWEEP_FILE) or _read_json(folder / LEGACY_MANIFEST) or {}
        name = header.get("sweep_name")
        raise StoreError(
            f"output_dir={str(folder)!r} holds another sweep ({name!r}, identity {held}); "
            f"use another output_dir or overwrite=true to replace it")


def clear_folder(folder: Path) -> None:
    """Remove a folder's esnsweep results (parts, index, header, temporaries); other files
    (Hydra's ``.hydra/`` record, a user's notes) stay."""
    folder = Path(folder)
    for p in folder.iterdir():
        if p.name.endswith(".parquet") or p.name in (SWEEP_FILE, LEGACY_MANIFEST, LEGACY_LOCK) \
                or p.name.startswith(".tmp-"):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
        elif p.name in (INDEX_DIR, REPORT_CACHE) and p.is_dir():
            shutil.rmtree(p, ignore_errors=True)


def read_index(folder: Path) -> dict:
    """The folder's merged index (no checksums verified): ``{"parts": {name: entry},
    "runs": [...], "rows": N, "total_networks": T, "complete": bool, ...header}``. Only parts
    that exist are listed, each once; ``rows`` counts their rows."""
    folder = Path(folder)
    header = _read_json(folder / SWEEP_FILE) or {}
    sources = []
    legacy = _read_json(folder / LEGACY_MANIFEST)
    if legacy:
        header = header or {k: v for k, v in legacy.items() if k not in ("parts", "runs")}
        sources.append(legacy)
    index_dir = folder / INDEX_DIR
    if index_dir.is_dir():
        for p in sorted(index_dir.glob("*.json"), key=lambda q: q.stat().st_mtime):
            data = _read_json(p)
            if data:
                sources.append(data)
    on_disk = {p.name for p in _parts(folder)}
    parts: dict = {}
    runs: list = []
    for src in sources:
        for name, entry in (src.get("parts") or {}).items():
            if name in on_disk:
                parts[name] = entry  # a later writer's entry (a recomputed part) wins
        runs += list(src.get("runs") or [])
    runs.sort(key=lambda r: r.get("finished_unix", 0))
    rows = sum(int(e.get("rows", 0)) for e in parts.values())
    total = header.get("total_networks")
    return {**header, "parts": parts, "runs": runs, "rows": rows,
            "complete": total is not None and rows == total and len(parts) == len(on_disk)}


class ResultStore:
    """A results folder for one sweep identity, opened by one writing process."""

    def __init__(self, folder: Path, identity: str, header: dict):
        self.folder = Path(folder)
        self.identity = identity
        self.header = header
        self.writer = f"{HOST}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self._own = {"writer": self.writer, "parts": {}, "runs": []}

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def open(cls, folder: Path, identity: str, header: dict, overwrite: bool = False):
        """Create or reopen a results folder; refuse one that holds another sweep (unless
        ``overwrite``: then its results are removed first)."""
        folder = Path(folder)
        check_folder(folder, identity, overwrite)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StoreError(
                f"output_dir={str(folder)!r} cannot be created: {e.strerror}") from None
        if overwrite:
            clear_folder(folder)
        store = cls(folder, identity, header)
        data = json.dumps({"format": FORMAT_VERSION, "identity": identity, **header},
                          indent=1, sort_keys=True, default=str).encode()
        try:
            if not _create_once(folder / SWEEP_FILE, data):
                check_folder(folder, identity, False)  # another sweep won a race to create it
        except OSError as e:
            raise _io_error(e, "the sweep header") from None
        return store

    # -- this writer's index -----------------------------------------------------------------
    def _write_own(self) -> None:
        index_dir = self.folder / INDEX_DIR
        data = json.dumps(self._own, indent=1, sort_keys=True, default=str).encode()
        try:
            index_dir.mkdir(exist_ok=True)
            atomic_write_bytes(index_dir / f"{self.writer}.json", data)
        except OSError as e:
            raise _io_error(e, "the part index") from None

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
        """Valid parts on disk -> their network ids. Removes stale temporaries and corrupt
        parts; records valid parts that no index lists (the parts are the truth)."""
        known: dict[str, list[dict]] = {}
        legacy = _read_json(self.folder / LEGACY_MANIFEST)
        if legacy is None and (self.folder / LEGACY_MANIFEST).exists():
            log(f"esnsweep: {LEGACY_MANIFEST} is unreadable; rebuilding the index from the parts")
        sources = [legacy or {}]
        index_dir = self.folder / INDEX_DIR
        if index_dir.is_dir():
            sources += [_read_json(p) or {} for p in index_dir.glob("*.json")]
        for src in sources:
            for name, entry in (src.get("parts") or {}).items():
                known.setdefault(name, []).append(entry)
        valid: dict[str, set[int]] = {}
        for p in sorted(self.folder.iterdir()):
            if p.name.startswith(".tmp-"):
                self._remove_if_stale(p)
                continue
            if not p.name.endswith(".parquet") or p.name.startswith("_"):
                continue
            ids = self._check_part(p, known.get(p.name, []))
            if ids is None:
                log(f"esnsweep: part {p.name} is corrupt or truncated; recomputing it")
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
                continue
            valid[p.name] = ids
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
        try:
            if entries:
                sha = _sha256(path)
                entry = next((e for e in entries if e.get("sha256") == sha), None)
                if entry is None:
                    return None
            else:
                meta = part_metadata(path)
                if not meta or meta.get("identity") != self.identity:
                    return None
            ids = set(pq.read_table(path, columns=["network_id"])
                      .column("network_id").to_pylist())
            if entries and len(ids) != entry.get("rows"):
                return None
            if not entries:
                self._record(path, len(ids))
            return ids
        except (OSError, pa.ArrowException, ValueError):
            return None

    def write_part(self, df: pd.DataFrame, metadata: dict) -> Path:
        """Write one chunk's rows atomically and record it in this writer's index."""
        ids = df["network_id"]
        name = part_name(int(ids.min()), int(ids.max()))
        path = self.folder / name
        table = pa.Table.from_pandas(df, preserve_index=False)
        meta = dict(table.schema.metadata or {})
        meta[b"esnsweep"] = json.dumps({**metadata, "identity": self.identity}, sort_keys=True,
                                       default=str).encode()
        table = table.replace_schema_metadata(meta)
        try:
            atomic_write(path, lambda f: pq.write_table(table, f, compression="zstd"))
        except OSError as e:
            raise _io_error(e, f"part {name}") from None
        self._record(path, len(df))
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


def load_results(path) -> pd.DataFrame:
    """All result rows of a results folder (or one part file), sorted by ``network_id``."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"results path {str(path)!r} does not exist")
    files = [path] if path.is_file() else sorted(path.glob("part-*.parquet"))
    if not files:
        raise FileNotFoundError(f"results path {str(path)!r} holds no esnsweep parquet parts")
    df = pd.concat([pq.read_table(f).to_pandas() for f in files], ignore_index=True)
    return df.sort_values("network_id", kind="stable").reset_index(drop=True)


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
