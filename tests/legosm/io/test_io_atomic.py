"""Atomic writes: nothing half-written is ever visible, temporaries are cleaned up."""
from __future__ import annotations

import pytest

from legosm.io.atomic import atomic_dir, atomic_path, atomic_write_bytes, atomic_write_text


def _hidden(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_write_text_and_bytes_replace(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "one")
    atomic_write_text(p, "two")
    assert p.read_text() == "two"
    atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert _hidden(tmp_path) == []


def test_atomic_path_cleans_up_on_error(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            assert tmp.parent == tmp_path and tmp.name.startswith(".a.txt.tmp-")
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert p.read_text() == "old" and _hidden(tmp_path) == []


def test_atomic_path_nested_keeps_final_name(tmp_path):
    with atomic_path(tmp_path / "bag", nested=True) as tmp:
        assert tmp.name == "bag" and tmp.parent.name.startswith(".bag.tmp-")
        tmp.mkdir()
        (tmp / "bag.db3").write_text("x")
    assert (tmp_path / "bag" / "bag.db3").is_file() and _hidden(tmp_path) == []


def test_atomic_dir(tmp_path):
    d = tmp_path / "out"
    with atomic_dir(d) as tmp:
        assert tmp.is_dir() and tmp.name.startswith(".out.tmp-") and not d.exists()
        (tmp / "f").write_text("1")
    assert (d / "f").read_text() == "1"

    with pytest.raises(FileExistsError):
        with atomic_dir(d):
            pass
    with atomic_dir(d, overwrite=True) as tmp:
        (tmp / "g").write_text("2")
    assert sorted(p.name for p in d.iterdir()) == ["g"]

    with pytest.raises(ValueError):
        with atomic_dir(d, overwrite=True) as tmp:
            (tmp / "h").write_text("3")
            raise ValueError("boom")
    assert sorted(p.name for p in d.iterdir()) == ["g"]
    assert _hidden(tmp_path) == []
