"""tools/perceived_objects.py: the learned backend's confirmed objects compared with a real house's
ground truth (a few views of one house)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

TOOL = Path(__file__).resolve().parents[2] / "tools" / "perceived_objects.py"


def _tool():
    spec = importlib.util.spec_from_file_location("perceived_objects", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_perceived_objects_are_counted_against_the_house(capsys):
    tool = _tool()
    from fasteqa.perception.learned.backend import LearnedBackend

    backend = LearnedBackend()
    counts = tool.check_house(backend, 17000, 12, 1)
    scene = backend.scene
    confirmed = scene.confirmed_ids()
    assert confirmed <= set(scene.objects) and counts["confirmed"] == len(confirmed) > 0
    assert counts["matched"] + counts["no such category"] + counts["none near"] == counts["confirmed"]
    assert 0 <= counts["room ok"] <= counts["matched"] and counts["color ok"] <= counts["color n"]
    # Every confirmed object was seen in enough views; the waiting ones were not.
    views = {t.id: len(t.views) for t in scene._objects}
    assert all(views[i] >= backend.config.min_object_views for i in confirmed)
    assert all(views[i] < backend.config.min_object_views for i in set(scene.objects) - confirmed)
    assert tool.main(["--seeds", "17000", "17001", "--views", "4"]) == 0
    out = capsys.readouterr().out
    assert "house 17000: confirmed" in out and out.strip().splitlines()[-1].startswith("all:")
