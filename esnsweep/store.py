"""Crash-safe, resumable parquet results: one folder per sweep, one part file per chunk.

Layout of a results folder::

    _manifest.json            sweep identity, resolved config, parts done (with sha256)
    _lock                     advisory lock serialising manifest updates between processes
    part-0000000-0002047.parquet   rows of network ids 0..2047 (first-last id of the chunk)
    ...

Names starting with ``_`` or ``.`` are ignored by pyarrow/pandas/polars/duckdb dataset
discovery, so ``pandas.read_parquet(folder)`` sees exactly the completed parts at every
instant. A part is written to ``.tmp-<name>-<pid>`` in the same folder, flushed, fsynced and
renamed; the folder is fsynced after the rename. A part's name is derived from its network
ids, so processes computing disjoint shards never write the same file.

On resume the parts on disk are the truth: each is checked against the manifest's checksum
(and read back when the manifest has no entry, e.g. after a crash between rename and manifest
update); a corrupt or truncated part is reported, removed and recomputed.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

MANIFEST = "_manifest.json"
LOCK = "_lock"
FORMAT_VERSION = 1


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


def atomic_write(path: Path, write) -> None:
    """Create ``path`` atomically: ``write(file)`` into a temporary in the same folder, flush,
    fsync, rename, fsync the folder. On any error the temporary is removed and nothing of
    ``path`` changes."""
    tmp = path.parent / f".tmp-{path.name}-{os.getpid()}"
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


def part_name(first_id: int, last_id: int) -> str:
    return f"part-{first_id:07d}-{last_id:07d}.parquet"


def _io_error(e: OSError, what: str) -> StoreError:
    reason = "disk full" if e.errno == errno.ENOSPC else (e.strerror or type(e).__name__)
    return StoreError(f"cannot write {what}: {reason}; completed parts are intact, rerun to resume")


class ResultStore:
    """A results folder for one sweep identity."""

    def __init__(self, folder: Path, identity: str, header: dict):
        self.folder = Path(folder)
        self.identity = identity
        self.header = header

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def open(cls, folder: Path, identity: str, header: dict, overwrite: bool = False):
        """Create or reopen a results folder; refuse one that holds another sweep."""
        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise StoreError(f"output_dir={str(folder)!r} is a file; give a folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StoreError(f"output_dir={str(folder)!r} cannot be created: {e.strerror}") from None
        store = cls(folder, identity, header)
        with store.locked():
            manifest = store.read_manifest()
            if manifest is not None and manifest.get("identity") != identity:
                if not overwrite:
                    raise StoreError(
                        f"output_dir={str(folder)!r} holds another sweep "
                        f"({manifest.get('sweep_name')!r}, identity {manifest.get('identity')}); "
                        f"use another output_dir or overwrite=true to replace it"
                    )
                store._clear()
                manifest = None
            elif manifest is None and any(folder.glob("*.parquet")):
                if not overwrite:
                    raise StoreError(
                        f"output_dir={str(folder)!r} holds parquet files but no esnsweep manifest; "
                        f"use another output_dir or overwrite=true to replace them"
                    )
                store._clear()
            if manifest is None:
                manifest = {"format": FORMAT_VERSION, "identity": identity, **header, "parts": {}}
                store.write_manifest(manifest)
        return store

    def _clear(self) -> None:
        for p in self.folder.iterdir():
            if p.name == LOCK:
                continue
            if p.name.endswith(".parquet") or p.name == MANIFEST or p.name.startswith(".tmp-"):
                p.unlink()
            elif p.is_dir() and p.name.startswith(".tmp"):
                shutil.rmtree(p)

    @contextlib.contextmanager
    def locked(self):
        with open(self.folder / LOCK, "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    # -- manifest --------------------------------------------------------------------------
    def read_manifest(self) -> dict | None:
        path = self.folder / MANIFEST
        if not path.exists():
            return None
        try:
            return json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise StoreError(
                f"{str(path)!r} is corrupt; use overwrite=true to start the sweep afresh"
            ) from None

    def write_manifest(self, manifest: dict) -> None:
        data = json.dumps(manifest, indent=1, sort_keys=True).encode()
        try:
            atomic_write_bytes(self.folder / MANIFEST, data)
        except OSError as e:
            raise _io_error(e, "the manifest") from None

    def update_manifest(self, fn) -> dict:
        with self.locked():
            manifest = self.read_manifest() or {}
            fn(manifest)
            self.write_manifest(manifest)
            return manifest

    # -- parts -----------------------------------------------------------------------------
    def scan(self, log=print) -> dict[str, set[int]]:
        """Valid parts on disk -> their network ids. Removes leftovers and corrupt parts."""
        manifest = self.read_manifest() or {}
        known = manifest.get("parts", {})
        valid: dict[str, set[int]] = {}
        for p in sorted(self.folder.iterdir()):
            if p.name.startswith(".tmp-"):
                # A temporary of a process that died mid-write; only stale ones are removed,
                # a live writer's (another shard) is left alone.
                pid = p.name.rsplit("-", 1)[-1]
                if not (pid.isdigit() and _pid_alive(int(pid))):
                    with contextlib.suppress(FileNotFoundError):
                        p.unlink()
                continue
            if not p.name.endswith(".parquet"):
                continue
            entry = known.get(p.name)
            ids = self._check_part(p, entry)
            if ids is None:
                log(f"esnsweep: part {p.name} is corrupt or truncated; recomputing it")
                p.unlink()
                if entry is not None:
                    self.update_manifest(lambda m: m.get("parts", {}).pop(p.name, None))
                continue
            valid[p.name] = ids
            if entry is None:
                self._record(p, len(ids))
        return valid

    def _check_part(self, path: Path, entry: dict | None):
        try:
            if entry is not None and _sha256(path) != entry.get("sha256"):
                return None
            table = pq.read_table(path, columns=["network_id"])
            ids = set(table.column("network_id").to_pylist())
            if entry is not None and len(ids) != entry.get("rows"):
                return None
            return ids
        except (OSError, pa.ArrowException, ValueError):
            return None

    def _record(self, path: Path, rows: int) -> None:
        entry = {"rows": rows, "sha256": _sha256(path)}
        self.update_manifest(lambda m: m.setdefault("parts", {}).__setitem__(path.name, entry))

    def write_part(self, df: pd.DataFrame, metadata: dict) -> Path:
        """Write one chunk's rows atomically and record it in the manifest."""
        ids = df["network_id"]
        name = part_name(int(ids.min()), int(ids.max()))
        path = self.folder / name
        table = pa.Table.from_pandas(df, preserve_index=False)
        meta = dict(table.schema.metadata or {})
        meta[b"esnsweep"] = json.dumps(metadata, sort_keys=True, default=str).encode()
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
    """The esnsweep metadata of the first part of a results folder, plus the manifest."""
    path = Path(path)
    files = [path] if path.is_file() else sorted(path.glob("part-*.parquet"))
    out: dict = {}
    if files:
        meta = pq.read_schema(files[0]).metadata or {}
        if b"esnsweep" in meta:
            out = json.loads(meta[b"esnsweep"])
    folder = path if path.is_dir() else path.parent
    mpath = folder / MANIFEST
    if mpath.exists():
        with contextlib.suppress(json.JSONDecodeError):
            out["manifest"] = json.loads(mpath.read_text())
    return out
