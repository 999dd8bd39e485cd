"""The whole state of a deployment in one file, and back: ``stealthnav dump`` / ``restore``.

A dump is a gzipped tar of

- ``tables/<table>.jsonl``: every row of every table the database has (read by
  reflection, so tables added by later revisions come along), one JSON array a
  row after a header line naming the columns and how each value is written;
- ``files/<path>``: every file of the data dir (scene arrays, caches, the admin
  token), but the SQLite database itself (its rows are in ``tables/``) and
  ``tmp/``;
- ``manifest.json`` (last): the format, the schema revision, and the size and
  SHA-256 of every member.

The rows are read in one transaction (a snapshot on SQLite and PostgreSQL), so
the tables agree with each other. Restoring checks the manifest and every
checksum before it writes anything, migrates the target database to the dump's
revision, loads the rows, then migrates it to this install's newest revision;
so a dump of an older schema restores into a newer install, and a dump moves
between SQLite and PostgreSQL. ``backup_sqlite`` copies a live SQLite file with
sqlite3's online backup API, safe while other processes write.
"""

from __future__ import annotations

import base64
import datetime as dt
import hashlib
import io
import json
import os
import sqlite3
import tarfile
import tempfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path, PurePosixPath
from typing import IO, Any

from alembic.script import ScriptDirectory
from sqlalchemy import Engine, MetaData, Table, delete, func, insert, select, text, types
from sqlalchemy.engine import make_url

from backend.store.migrate import alembic_config, current_revision, upgrade_database

FORMAT = "stealthnav-dump"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
SKIPPED_DIRS = ("tmp",)
"""Data-dir folders a dump leaves out (files being written)."""
VERSION_TABLE = "alembic_version"
BATCH = 500


class ArchiveError(ValueError):
    """A dump that cannot be read or restored: the sentence says why and what to do."""


@dataclass(frozen=True)
class DumpSummary:
    """What a dump holds (or what a restore wrote)."""

    revision: str | None
    tables: dict[str, int]
    """Rows per table."""
    files: int
    bytes: int
    """Bytes of the data dir's files."""

    def describe(self) -> str:
        rows = sum(self.tables.values())
        return (
            f"{rows} rows in {len(self.tables)} tables, {self.files} files "
            f"({self.bytes / 1e6:.1f} MB), schema revision {self.revision}"
        )


# ---------------------------------------------------------------------- values
def _kind(column_type: types.TypeEngine[Any]) -> str:
    """How a column's values are written: as JSON as they are, or tagged by their type."""
    if isinstance(column_type, types.JSON):
        return "json"
    if isinstance(column_type, types.LargeBinary):
        return "bytes"
    if isinstance(column_type, types.DateTime):
        return "datetime"
    if isinstance(column_type, types.Date):
        return "date"
    if isinstance(column_type, types.Time):
        return "time"
    if isinstance(column_type, types.Numeric) and not isinstance(column_type, types.Float):
        return "decimal"
    return "plain"


def _encode(kind: str, value: Any) -> Any:
    if value is None or kind in ("json", "plain"):
        return value
    if kind == "bytes":
        return base64.b64encode(bytes(value)).decode("ascii")
    if kind in ("datetime", "date", "time"):
        return value.isoformat()
    return str(value)  # decimal


def _decode(kind: str, value: Any) -> Any:
    if value is None or kind in ("json", "plain"):
        return value
    if kind == "bytes":
        return base64.b64decode(value)
    if kind == "datetime":
        return dt.datetime.fromisoformat(value)
    if kind == "date":
        return dt.date.fromisoformat(value)
    if kind == "time":
        return dt.time.fromisoformat(value)
    return Decimal(value)


def reflect(engine: Engine) -> MetaData:
    """Every table the database at ``engine`` has (its default schema), as it is there."""
    meta = MetaData()
    meta.reflect(bind=engine)
    return meta


def _data_tables(meta: MetaData) -> list[Table]:
    """The tables holding data, parents before children (the version table apart)."""
    return [t for t in meta.sorted_tables if t.name != VERSION_TABLE]


def _order(table: Table) -> list[Any]:
    return list(table.primary_key.columns) or list(table.columns)


def table_rows(engine: Engine, table: Table) -> list[tuple[Any, ...]]:
    """Every row of ``table``, in primary-key order (for comparing two databases)."""
    with engine.connect() as conn:
        return [tuple(r) for r in conn.execute(select(table).order_by(*_order(table)))]


# ---------------------------------------------------------------------- data dir files
def _data_files(data_dir: Path, database_url: str) -> Iterator[tuple[str, Path]]:
    """(name in the archive, path) of every file of the data dir that a dump carries."""
    root = data_dir.resolve()
    database = make_url(database_url)
    skip: set[Path] = set()
    if database.get_backend_name() == "sqlite" and database.database:
        db = Path(database.database).resolve()
        skip = {db, db.with_name(db.name + "-wal"), db.with_name(db.name + "-shm"),
                db.with_name(db.name + "-journal")}  # fmt: skip
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        if here == root:
            dirnames[:] = [d for d in dirnames if d not in SKIPPED_DIRS]
        dirnames.sort()
        for name in sorted(filenames):
            path = here / name
            if path in skip or not path.is_file():
                continue
            yield path.relative_to(root).as_posix(), path


def _sha256_file(path: Path) -> tuple[str, int]:
    digest = hashlib.sha256()
    size = 0
    with path.open("rb") as f:
        while chunk := f.read(1 << 20):
            digest.update(chunk)
            size += len(chunk)
    return digest.hexdigest(), size


# ---------------------------------------------------------------------- dump
def dump(engine: Engine, data_dir: Path, out: Path) -> DumpSummary:
    """Write every table of ``engine``'s database and every file of ``data_dir`` to ``out``."""
    url = engine.url.render_as_string(hide_password=False)
    meta = reflect(engine)
    if VERSION_TABLE not in meta.tables:
        raise ArchiveError(
            "The database was never migrated, so there is nothing to dump; "
            "check DATABASE_URL and --data-dir."
        )
    if out.resolve().is_relative_to(data_dir.resolve()):
        raise ArchiveError(
            f"{out} is inside the data dir, so the dump would hold itself; write it elsewhere."
        )
    members: dict[str, dict[str, Any]] = {}
    counts: dict[str, int] = {}
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, partial = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".part")
    os.close(fd)
    try:
        with tarfile.open(partial, "w:gz") as tar:
            with _snapshot(engine) as conn:
                revision = conn.execute(text(f"SELECT version_num FROM {VERSION_TABLE}")).scalar()
                for table in _data_tables(meta):
                    with tempfile.TemporaryFile() as buf:
                        counts[table.name] = _write_table(conn, table, buf)
                        members[f"tables/{table.name}.jsonl"] = _add(
                            tar, f"tables/{table.name}.jsonl", buf
                        )
            files, total = 0, 0
            for name, path in _data_files(data_dir, url):
                sha, size = _sha256_file(path)
                tar.add(path, arcname=f"files/{name}", recursive=False)
                members[f"files/{name}"] = {"sha256": sha, "size": size}
                files, total = files + 1, total + size
            manifest = {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "created_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                "revision": revision,
                "database": engine.dialect.name,
                "tables": counts,
                "members": members,
            }
            raw = json.dumps(manifest, indent=1, sort_keys=True).encode()
            info = tarfile.TarInfo(MANIFEST)
            info.size = len(raw)
            tar.addfile(info, io.BytesIO(raw))
        os.replace(partial, out)
    finally:
        Path(partial).unlink(missing_ok=True)
    return DumpSummary(revision=revision, tables=counts, files=files, bytes=total)


@contextmanager
def _snapshot(engine: Engine) -> Iterator[Any]:
    """A connection whose reads all see the database as it was at their first read."""
    if engine.dialect.name == "sqlite":
        with engine.connect() as conn:
            conn.exec_driver_sql("BEGIN")  # one read transaction (WAL: writers go on)
            try:
                yield conn
            finally:
                conn.rollback()
    else:
        with engine.connect().execution_options(isolation_level="REPEATABLE READ") as conn:
            yield conn


def _write_table(conn: Any, table: Table, buf: IO[bytes]) -> int:
    columns = [c.name for c in table.columns]
    kinds = [_kind(c.type) for c in table.columns]
    buf.write(json.dumps({"columns": columns, "kinds": kinds}).encode() + b"\n")
    n = 0
    result = conn.execute(select(table).order_by(*_order(table))).yield_per(BATCH)
    for row in result:
        values = [_encode(k, v) for k, v in zip(kinds, row, strict=True)]
        buf.write(json.dumps(values, separators=(",", ":")).encode() + b"\n")
        n += 1
    return n


def _add(tar: tarfile.TarFile, name: str, buf: IO[bytes]) -> dict[str, Any]:
    size = buf.tell()
    buf.seek(0)
    digest = hashlib.sha256()
    while chunk := buf.read(1 << 20):
        digest.update(chunk)
    buf.seek(0)
    info = tarfile.TarInfo(name)
    info.size = size
    info.mtime = int(dt.datetime.now(dt.UTC).timestamp())
    tar.addfile(info, buf)
    return {"sha256": digest.hexdigest(), "size": size}


# ---------------------------------------------------------------------- restore
def read_manifest(archive: Path) -> dict[str, Any]:
    """The manifest of ``archive``, once every member is checked against it.

    Raises :class:`ArchiveError` for a file that is not a dump, a damaged one, or
    one of a newer format.
    """
    try:
        with tarfile.open(archive, "r:gz") as tar:
            try:
                raw = tar.extractfile(MANIFEST)
            except KeyError:
                raw = None
            if raw is None:
                raise ArchiveError(f"{archive} is not a Stealthnav dump: it has no {MANIFEST}.")
            try:
                manifest = json.loads(raw.read())
            except ValueError as exc:
                raise ArchiveError(f"{archive}: its {MANIFEST} is not JSON ({exc}).") from exc
            if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
                raise ArchiveError(
                    f"{archive} is not a Stealthnav dump (its manifest says otherwise)."
                )
            if manifest.get("format_version") != FORMAT_VERSION:
                raise ArchiveError(
                    f"{archive} is a dump of format {manifest.get('format_version')}; this "
                    f"install reads format {FORMAT_VERSION}: restore it with the version that made it."
                )
            expected = dict(manifest.get("members") or {})
            for info in tar:
                if info.name == MANIFEST:
                    continue
                _check_name(archive, info.name)
                want = expected.pop(info.name, None)
                if want is None:
                    raise ArchiveError(
                        f"{archive} holds {info.name}, which its manifest does not list."
                    )
                if not info.isfile():
                    raise ArchiveError(f"{archive}: {info.name} is not a plain file.")
                member = tar.extractfile(info)
                assert member is not None  # a plain file
                digest = hashlib.sha256()
                while chunk := member.read(1 << 20):
                    digest.update(chunk)
                if digest.hexdigest() != want["sha256"] or info.size != want["size"]:
                    raise ArchiveError(
                        f"{archive} is damaged: {info.name} does not match the checksum of its "
                        "manifest. Use another copy of the dump."
                    )
            if expected:
                raise ArchiveError(
                    f"{archive} is incomplete: {len(expected)} members of its manifest are "
                    f"missing (e.g. {sorted(expected)[0]})."
                )
    except (tarfile.TarError, OSError, EOFError, zlib.error) as exc:
        if isinstance(exc, FileNotFoundError):
            raise ArchiveError(f"{archive} does not exist.") from exc
        raise ArchiveError(
            f"{archive} is not a readable Stealthnav dump (a gzipped tar): {exc}."
        ) from exc
    return manifest


def _check_name(archive: Path, name: str) -> None:
    parts = PurePosixPath(name).parts
    if (
        len(parts) < 2
        or parts[0] not in ("tables", "files")
        or name.startswith("/")
        or any(p in ("..", "") for p in parts)
    ):
        raise ArchiveError(f"{archive} holds '{name}', which is no place a dump writes to.")


def _is_empty(engine: Engine, meta: MetaData) -> dict[str, int]:
    """The tables of the database that already hold rows, with their counts."""
    full = {}
    with engine.connect() as conn:
        for table in _data_tables(meta):
            n = conn.execute(select(func.count()).select_from(table)).scalar_one()
            if n:
                full[table.name] = int(n)
    return full


def restore(archive: Path, engine: Engine, data_dir: Path, *, replace: bool = False) -> DumpSummary:
    """Make the database of ``engine`` and ``data_dir`` hold what ``archive`` holds.

    The target must be empty (no rows, no data-dir files but an admin token) unless
    ``replace``, which first deletes every row and file there.
    """
    manifest = read_manifest(archive)
    url = engine.url.render_as_string(hide_password=False)
    revision = manifest.get("revision")
    known = {s.revision for s in ScriptDirectory.from_config(alembic_config(url)).walk_revisions()}
    if revision not in known:
        raise ArchiveError(
            f"{archive} is at schema revision {revision}, which this install does not know "
            "(a newer Stealthnav made it): restore it with that version or a newer one."
        )
    at = current_revision(url)
    if at is not None and at != revision:
        if not replace:
            raise ArchiveError(
                f"The database is at schema revision {at} and the dump at {revision}; restore "
                "into an empty database, or pass --replace to start it over."
            )
        _drop_all(engine)
    meta = reflect(engine)
    if replace:
        _clear(engine, meta, data_dir, url)
    else:
        full = _is_empty(engine, meta)
        present = [n for n, _p in _data_files(data_dir, url) if n != "admin_token"]
        if full or present:
            what = ", ".join(f"{n} ({c} rows)" for n, c in full.items()) or f"{len(present)} files"
            raise ArchiveError(
                f"The target already holds data: {what}. Restore into an empty database and "
                "data dir, or pass --replace to overwrite them."
            )
    upgrade_database(url, revision)  # the dump's schema, to load its rows as they are
    meta = reflect(engine)
    files = total = 0
    with tarfile.open(archive, "r:gz") as tar:
        with engine.begin() as conn:
            for table in _data_tables(meta):
                name = f"tables/{table.name}.jsonl"
                if name not in manifest["members"]:
                    continue
                member = tar.extractfile(name)
                assert member is not None  # checked by read_manifest
                _load_table(conn, table, member)
            if engine.dialect.name == "postgresql":
                _reset_sequences(conn, meta)
        root = data_dir.resolve()
        for info in tar:
            if not info.name.startswith("files/"):
                continue
            target = (root / info.name.removeprefix("files/")).resolve()
            if not target.is_relative_to(root):
                raise ArchiveError(f"{archive} holds '{info.name}', outside the data dir.")
            target.parent.mkdir(parents=True, exist_ok=True)
            source = tar.extractfile(info)
            assert source is not None
            partial = target.with_name(f".{target.name}.restoring")
            with partial.open("wb") as f:
                while chunk := source.read(1 << 20):
                    f.write(chunk)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(partial, info.mode & 0o777)
            os.replace(partial, target)
            files, total = files + 1, total + info.size
    upgrade_database(url)  # then on to this install's newest schema
    return DumpSummary(
        revision=current_revision(url), tables=dict(manifest["tables"]), files=files, bytes=total
    )


def _load_table(conn: Any, table: Table, member: IO[bytes]) -> None:
    header = json.loads(member.readline())
    columns, kinds = header["columns"], header["kinds"]
    unknown = [c for c in columns if c not in table.columns]
    if unknown:
        raise ArchiveError(
            f"The dump's table {table.name} has columns this database lacks: {', '.join(unknown)}."
        )
    # A time without a zone (SQLite keeps none) is UTC, as the service writes it.
    aware = {c.name for c in table.columns if getattr(c.type, "timezone", False)}
    batch: list[dict[str, Any]] = []
    for line in member:
        row = {c: _decode(k, v) for c, k, v in zip(columns, kinds, json.loads(line), strict=True)}
        for c in aware:
            value = row.get(c)
            if isinstance(value, dt.datetime) and value.tzinfo is None:
                row[c] = value.replace(tzinfo=dt.UTC)
        batch.append(row)
        if len(batch) >= BATCH:
            conn.execute(insert(table), batch)
            batch = []
    if batch:
        conn.execute(insert(table), batch)


def _reset_sequences(conn: Any, meta: MetaData) -> None:
    """Move PostgreSQL's id sequences past the restored ids (tables with integer keys)."""
    for table in _data_tables(meta):
        for column in table.primary_key.columns:
            if not isinstance(column.type, types.Integer):
                continue
            seq = conn.execute(
                text("SELECT pg_get_serial_sequence(:t, :c)"), {"t": table.name, "c": column.name}
            ).scalar()
            if seq:
                conn.execute(
                    text(
                        f'SELECT setval(:s, COALESCE((SELECT MAX("{column.name}") FROM "{table.name}"), 0) + 1, false)'
                    ),
                    {"s": seq},
                )


def _clear(engine: Engine, meta: MetaData, data_dir: Path, url: str) -> None:
    with engine.begin() as conn:
        for table in reversed(_data_tables(meta)):
            conn.execute(delete(table))
    for _name, path in _data_files(data_dir, url):
        path.unlink()


def _drop_all(engine: Engine) -> None:
    """Drop every table (a database at another revision is started over with ``--replace``)."""
    meta = reflect(engine)
    meta.drop_all(engine)


# ---------------------------------------------------------------------- backup of SQLite
def backup_sqlite(database_url: str, out: Path) -> dict[str, int]:
    """Copy the SQLite database at ``database_url`` to ``out`` while it is in use.

    sqlite3's online backup API copies the pages in one step within a read
    transaction: a consistent snapshot, which in WAL mode does not hold up the
    writers of other processes. The copy is checked (``PRAGMA integrity_check``)
    and its row counts returned.
    """
    url = make_url(database_url)
    if url.get_backend_name() != "sqlite" or not url.database or url.database == ":memory:":
        raise ArchiveError(
            "backup copies the SQLite file of a data dir; this database is "
            f"{url.get_backend_name()}: use 'stealthnav dump' (or the database's own tools)."
        )
    source_path = Path(url.database)
    if not source_path.is_file():
        raise ArchiveError(f"There is no database at {source_path}; check --data-dir.")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.part")
    partial.unlink(missing_ok=True)
    source = sqlite3.connect(source_path, timeout=30)  # read only by the backup
    try:
        target = sqlite3.connect(partial)
        try:
            source.backup(target)
            ok = target.execute("PRAGMA integrity_check").fetchone()[0]
            if ok != "ok":
                raise ArchiveError(f"The copy failed its integrity check: {ok}.")
            names = [r[0] for r in target.execute(
                "SELECT name FROM sqlite_master WHERE type='table' AND name NOT LIKE 'sqlite_%'")]  # fmt: skip
            counts = {n: target.execute(f'SELECT COUNT(*) FROM "{n}"').fetchone()[0] for n in names}
        finally:
            target.close()
    finally:
        source.close()
    os.replace(partial, out)
    return counts
