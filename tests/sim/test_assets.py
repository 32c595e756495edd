"""The curated furniture assets, their loader and the tool that rebuilds them."""

from __future__ import annotations

import importlib.util
import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fasteqa.errors import SceneError
from fasteqa.sim.procedural import assets
from fasteqa.sim.procedural.mesh import ROLES
from fasteqa.sim.procedural.scene import OBJECT_CATEGORIES

REPO = Path(__file__).resolve().parents[2]
REQUIRED = (
    "bed",
    "sofa",
    "armchair",
    "chair",
    "dining table",
    "desk",
    "coffee table",
    "tv",
    "lamp",
    "plant",
    "bookshelf",
    "wardrobe",
    "nightstand",
    "toilet",
    "washbasin",
    "fridge",
    "stove",
    "kitchen cabinet",
    "washing machine",
)
DEBIAN_FURNITURE = Path("/usr/share/sweethome3d/furniture")


def load_tool():
    spec = importlib.util.spec_from_file_location("build_assets", REPO / "tools" / "build_assets.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def check_mesh(mesh, fills_box: bool = True) -> None:
    n = len(mesh.positions)
    assert n > 0 and mesh.n_triangles > 0
    for a in (mesh.positions, mesh.normals, mesh.uvs):
        assert np.all(np.isfinite(a))
    assert mesh.faces.min() >= 0 and mesh.faces.max() < n
    f = mesh.faces
    assert np.all((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))  # no degenerate faces
    assert mesh.vertex_material.shape == (n,) and mesh.vertex_material.max() < len(mesh.materials)
    lo, hi = mesh.positions.min(0), mesh.positions.max(0)  # the canonical unit box
    if fills_box:
        np.testing.assert_allclose(lo, [-0.5, -0.5, 0.0], atol=2e-3)
        np.testing.assert_allclose(hi, [0.5, 0.5, 1.0], atol=2e-3)
    else:  # inside it, standing on the floor
        assert np.all(lo >= [-0.5, -0.5, 0.0]) and np.all(hi <= [0.5, 0.5, 1.0]) and lo[2] == 0.0
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-3)
    assert all(m.role in ROLES for m in mesh.materials)
    assert any(m.role in ("main", "light") for m in mesh.materials)


@pytest.mark.parametrize("category", REQUIRED + ("bathtub", "shower"))
def test_required_categories_have_loadable_models(category):
    keys = assets.model_keys(category)
    assert keys, f"no asset model for {category}"
    for key in keys:
        mesh = assets.load_model(key)
        check_mesh(mesh)
        assert mesh.n_triangles <= 4000
        for m in mesh.materials:
            if m.texture is not None:
                assert m.texture.dtype == np.uint8 and max(m.texture.shape[:2]) <= 128
    assert assets.load_model(keys[0]) is assets.load_model(keys[0])  # cached


def test_manifest_licences_and_attribution():
    folder = assets.assets_dir()
    assert folder is not None
    man = assets.manifest()
    attribution = (folder / "ATTRIBUTION.md").read_text(encoding="utf-8")
    assert "creativecommons.org/publicdomain/zero/1.0" in attribution
    assert "creativecommons.org/licenses/by/3.0" in attribution
    for key, rec in man.items():
        assert rec["category"] in OBJECT_CATEGORIES
        assert rec["license"] in ("CC0", "CC-BY-3.0")
        assert rec["creator"] and rec["name"]
        assert f"| {key} | {rec['name']} | {rec['creator']} | {rec['license']} |" in attribution
        assert (folder / rec["file"]).is_file()
    n_cc0 = sum(r["license"] == "CC0" for r in man.values())
    assert n_cc0 > len(man) / 2  # CC0 wherever the catalogue has a model
    total = sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())
    assert total < 30e6


def test_unknown_category_and_key():
    assert assets.model_keys("spaceship") == ()
    with pytest.raises(SceneError, match="spaceship"):
        assets.load_model("spaceship")


def test_primitive_models_cover_every_category():
    for category in OBJECT_CATEGORIES:
        check_mesh(assets.primitive_mesh(category), fills_box=False)
    tv = assets.primitive_mesh("tv")
    screen = [i for i, m in enumerate(tv.materials) if m.role == "screen"]
    assert screen and np.all(tv.positions[np.isin(tv.vertex_material, screen)][:, 0] > 0.3)  # front = +x


def write_sh3f(path: Path) -> None:
    """A tiny library: a 100 x 200 x 50 cm box (OBJ, y up, front +z) with a screen on its front."""
    props = "\n".join(
        [
            "id=Test",
            "license=Public domain",
            "",
            "id#1=Test#box",
            "name#1=Test box",
            "category#1=Living room",
            "model#1=/test/box/box.obj",
            "width#1=100",
            "depth#1=50",
            "height#1=200",
            "creator#1=Tester \\u00e9",
            "",
        ]
    )
    v = [(x, y, z) for x in (-50, 50) for y in (0, 200) for z in (-25, 25)]
    quads = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    obj = ["mtllib box.mtl"] + [f"v {x} {y} {z}" for x, y, z in v]
    obj += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "usemtl body"]
    obj += ["f " + " ".join(f"{i}/{k + 1}" for k, i in enumerate(q)) for q in quads]
    obj += ["v -40 20 26", "v 40 20 26", "v 40 180 26", "v -40 180 26", "usemtl screen", "f 9 10 11 12"]
    mtl = "newmtl body\nKd 0.5 0.4 0.3\nmap_Kd wood.png\n\nnewmtl screen\nKd 0.1 0.1 0.1\n"
    png = io.BytesIO()
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (256, 200, 3), dtype=np.uint8)).save(png, "PNG")
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("PluginFurnitureCatalog.properties", props)
        z.writestr("LICENSE.TXT", "public domain")
        z.writestr("test/box/box.obj", "\n".join(obj) + "\n")
        z.writestr("test/box/box.mtl", mtl)
        z.writestr("test/box/wood.png", png.getvalue())


def test_build_tool_on_a_synthetic_library(tmp_path, monkeypatch):
    tool = load_tool()
    write_sh3f(tmp_path / "Test.sh3f")
    selection = {
        "models": {
            "tv_test": {
                "library": "Test.sh3f",
                "model": "test/box/box.obj",
                "category": "tv",
                "roles": {"screen": "screen"},
            }
        }
    }
    (tmp_path / "sel.json").write_text(json.dumps(selection))
    out = tmp_path / "out"
    rc = tool.main(
        ["--furniture-dir", str(tmp_path), "--selection", str(tmp_path / "sel.json"), "--out", str(out)]
    )
    assert rc == 0
    rec = json.loads((out / "manifest.json").read_text())["models"]["tv_test"]
    assert rec["license"] == "CC0" and rec["creator"] == "Tester é" and rec["size_cm"] == [100, 50, 200]
    assert (out / "licenses" / "Test.txt").read_text() == "public domain"
    monkeypatch.setenv(assets.ASSETS_ENV, str(out))
    assert assets.model_keys("tv") == ("tv_test",)
    mesh = assets.load_model("tv_test")
    check_mesh(mesh)
    roles = {m.name: m.role for m in mesh.materials}
    assert roles == {"body": "main", "screen": "screen"}
    body = next(m for m in mesh.materials if m.name == "body")
    assert body.texture is not None and body.texture.shape == (128, 100, 3)
    screen = mesh.positions[mesh.vertex_material == [m.name for m in mesh.materials].index("screen")]
    np.testing.assert_allclose(screen[:, 0], 0.5, atol=1e-3)  # the OBJ's front (+z) is the model's +x
    # OBJ x (width 100 cm) is the model's y, OBJ y (height) its z: the screen spans 80 % of the width
    np.testing.assert_allclose([screen[:, 1].min(), screen[:, 1].max()], [-0.4, 0.4], atol=1e-3)


def test_decimation_reaches_the_budget(tmp_path):
    tool = load_tool()
    g = np.linspace(0.0, 1.0, 60)
    x, y = np.meshgrid(g, g)
    P = np.column_stack([x.ravel(), y.ravel(), 0.1 * np.sin(6 * x.ravel()) * np.cos(5 * y.ravel())])
    idx = np.arange(60 * 60).reshape(60, 60)
    F = np.concatenate(
        [
            np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:]], -1).reshape(-1, 3),
            np.stack([idx[:-1, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 3),
        ]
    )
    P2, F2 = tool._decimate(P, F, 500)
    assert len(F2) <= 750 and F2.max() < len(P2)
    P3, F3 = tool._cluster(P, F, 300)
    assert 0 < len(F3) <= 300 and F3.max() < len(P3)


@pytest.mark.skipif(
    not (DEBIAN_FURNITURE / "BlendSwap-CC-0.sh3f").exists(), reason="sweethome3d-furniture is not installed"
)
def test_build_tool_on_the_debian_package(tmp_path, monkeypatch):
    tool = load_tool()
    out = tmp_path / "assets"
    assert tool.main(["--only", "nightstand_bs0", "--out", str(out)]) == 0
    monkeypatch.setenv(assets.ASSETS_ENV, str(out))
    assert assets.model_keys("nightstand") == ("nightstand_bs0",)
    check_mesh(assets.load_model("nightstand_bs0"))
    rec = assets.manifest()["nightstand_bs0"]
    assert rec["license"] == "CC0" and rec["creator"] == "Nhumrod"


def test_missing_assets_fall_back_with_a_warning(monkeypatch):
    monkeypatch.setattr(assets, "assets_dir", lambda: None)
    assets._warn_missing.cache_clear()
    with pytest.warns(RuntimeWarning, match=assets.ASSETS_ENV):
        assert assets.model_keys("bed") == ()
    with pytest.raises(SceneError, match="no assets folder"):
        assets.load_model("bed_bs0_bed2")
