"""The on-disk response cache."""

from __future__ import annotations

import json

import pytest

from fasteqa.perception import cache as cache_mod
from fasteqa.perception.cache import ResponseCache


def test_key_covers_every_input():
    base = dict(role="reasoner", model="m", prompt="p", image_hashes=("a", "b"), params={"temperature": 0})
    k = ResponseCache.key(**base)
    assert k == ResponseCache.key(**base) and len(k) == 64
    variants = [
        dict(base, role="judge"),
        dict(base, model="m2"),
        dict(base, prompt="p2"),
        dict(base, image_hashes=("b", "a")),
        dict(base, image_hashes=("a",)),
        dict(base, params={"temperature": 0.5}),
        dict(base, params={"temperature": 0, "seed": 1}),
    ]
    assert len({ResponseCache.key(**v) for v in variants} | {k}) == len(variants) + 1


def test_roundtrip_across_instances_and_counters(tmp_path):
    c = ResponseCache(tmp_path / "c")
    k = ResponseCache.key("parser", "m", "hello")
    assert c.get(k) is None and c.misses == 1
    c.put(k, {"text": "hi", "n": 3}, role="parser", model="m")
    again = ResponseCache(tmp_path / "c")
    assert again.get(k) == {"text": "hi", "n": 3} and again.hits == 1
    entry = json.loads(c.path(k).read_text())
    assert set(entry) == {"format", "key", "role", "model", "value"}
    assert len(c) == 1


def test_disabled_cache_is_a_no_op(tmp_path):
    c = ResponseCache(tmp_path / "off", enabled=False)
    k = ResponseCache.key("r", "m", "p")
    c.put(k, {"x": 1})
    assert c.get(k) is None and len(c) == 0
    assert not (tmp_path / "off").exists()


def test_writes_are_atomic(tmp_path, monkeypatch):
    c = ResponseCache(tmp_path / "c")
    k = ResponseCache.key("r", "m", "p")
    c.put(k, {"x": 1})

    def broken_dump(obj, f, **kw):
        f.write('{"half": ')
        raise OSError("disk full")

    monkeypatch.setattr(cache_mod.json, "dump", broken_dump)
    with pytest.raises(OSError, match="disk full"):
        c.put(k, {"x": 2})
    monkeypatch.undo()
    assert c.get(k) == {"x": 1}  # the old entry is intact
    assert [p.name for p in c.path(k).parent.iterdir()] == [c.path(k).name]  # no temporary left


def test_corrupt_or_foreign_entries_are_misses(tmp_path):
    c = ResponseCache(tmp_path / "c")
    k = ResponseCache.key("r", "m", "p")
    c.path(k).parent.mkdir(parents=True)
    c.path(k).write_text("{not json")
    assert c.get(k) is None
    c.path(k).write_text(json.dumps({"key": "other", "value": {}}))
    assert c.get(k) is None
    c.put(k, {"ok": True})
    assert c.get(k) == {"ok": True}
