"""The scene files' store: bytes in the database behind put/read/exists/delete, the data dir a cache."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from sqlalchemy import update

from backend.store import DataDir, make_engine, make_session_factory, upgrade_database
from backend.store.blobs import CachedFileStore, DatabaseFileStore
from backend.store.models import StoredFile


@pytest.fixture(
    params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)],
)
def database(
    request: pytest.FixtureRequest, tmp_path: Path, postgres_schema_factory: Callable[[], str]
) -> Iterator[str]:
    url = (
        f"sqlite:///{tmp_path / 'files.db'}"
        if request.param == "sqlite"
        else postgres_schema_factory()
    )
    upgrade_database(url)
    yield url


@pytest.fixture
def store(database: str) -> Iterator[DatabaseFileStore]:
    engine = make_engine(database)
    yield DatabaseFileStore(make_session_factory(engine))
    engine.dispose()


def test_put_read_exists_delete_round_trip(store: DatabaseFileStore) -> None:
    data = bytes(range(256)) * 1000 + b"\0"  # every byte value, NULs included
    assert not store.exists("scenes/a.npz")
    with pytest.raises(FileNotFoundError, match="scenes/a.npz"):
        store.read("scenes/a.npz")
    store.put("scenes/a.npz", data)
    assert store.exists("scenes/a.npz") and store.read("scenes/a.npz") == data
    store.put("scenes/a.npz", b"replaced")
    assert store.read("scenes/a.npz") == b"replaced"
    store.put("scenes/b.npz", b"")
    assert store.read("scenes/b.npz") == b""
    assert store.names("scenes/") == ["scenes/a.npz", "scenes/b.npz"]
    assert store.names("scenes/a") == ["scenes/a.npz"] and store.names("cache/") == []
    store.delete("scenes/a.npz")
    store.delete("scenes/never.npz")  # forgetting what is not there is no error
    assert not store.exists("scenes/a.npz") and store.names() == ["scenes/b.npz"]


def test_damaged_bytes_are_refused(store: DatabaseFileStore, database: str) -> None:
    store.put("scenes/c.npz", b"the right bytes")
    engine = make_engine(database)
    with engine.begin() as conn:
        conn.execute(update(StoredFile).values(data=b"the wrong bytes"))
    engine.dispose()
    with pytest.raises(OSError, match="damaged"):
        store.read("scenes/c.npz")


def test_a_second_data_dir_reads_what_the_first_stored(
    store: DatabaseFileStore, tmp_path: Path
) -> None:
    first = CachedFileStore(store, DataDir(tmp_path / "first"))
    second = CachedFileStore(store, DataDir(tmp_path / "second"))
    first.put("scenes/d.npz", b"arrays of d")
    assert (tmp_path / "first" / "scenes" / "d.npz").read_bytes() == b"arrays of d"
    assert not (tmp_path / "second" / "scenes" / "d.npz").exists()
    assert second.exists("scenes/d.npz") and second.read("scenes/d.npz") == b"arrays of d"
    assert (tmp_path / "second" / "scenes" / "d.npz").read_bytes() == b"arrays of d"  # cached
    (tmp_path / "second" / "scenes" / "d.npz").unlink()  # a lost cache is fetched again
    assert second.read("scenes/d.npz") == b"arrays of d"
    first.delete("scenes/d.npz")
    assert not second.exists("scenes/d.npz")
    assert not (tmp_path / "first" / "scenes" / "d.npz").exists()


def test_adopt_uploads_only_what_the_data_dir_alone_holds(
    store: DatabaseFileStore, tmp_path: Path
) -> None:
    data = DataDir(tmp_path / "old")
    data.put("scenes/old.npz", b"kept from before")
    data.put("scenes/both.npz", b"local copy")
    store.put("scenes/both.npz", b"database copy")
    files = CachedFileStore(store, data)
    adopted = files.adopt(["scenes/old.npz", "scenes/both.npz", "scenes/gone.npz", ""])
    assert adopted == ["scenes/old.npz"]
    assert store.read("scenes/old.npz") == b"kept from before"
    assert store.read("scenes/both.npz") == b"database copy"  # the database's copy wins
    assert files.adopt(["scenes/old.npz"]) == []  # a second start uploads nothing
