"""Furniture models: the curated Sweet Home 3D assets and the primitive tier.

Every model is a ``mesh.Mesh`` in the canonical frame (unit box, front +x, up +z; see mesh.py).
``model_keys(category)`` lists the asset keys of a category; ``load_model(key)`` reads one;
``primitive_mesh(category)`` builds the boxes-and-cylinders model of the primitive tier (also used
for objects without a model).

Where the assets live: the repository's ``assets/`` folder (``manifest.json``, ``models/*.npz``,
``textures/*.png``, ``ATTRIBUTION.md``, ``licenses/``; rebuilt by ``tools/build_assets.py``), found
relative to this file in a source checkout or an editable install, or wherever ``$FASTEQA_ASSETS``
points. A plain wheel install does not carry them: ``model_keys`` then returns () (with one
warning) and furnished houses are drawn with primitive shapes.
"""

from __future__ import annotations

import functools
import json
import os
import warnings
from pathlib import Path

import numpy as np
from PIL import Image

from fasteqa.errors import SceneError
from fasteqa.sim.procedural.mesh import ROLES, Material, Mesh, MeshBuilder, box, cylinder

# ----------------------------------------------------------------------------- primitive furniture

_FIXED = {  # colours of the parts that do not take the object's palette colour
    "wood": (0.45, 0.31, 0.2),
    "white": (0.92, 0.92, 0.9),
    "dark": (0.12, 0.12, 0.13),
    "metal": (0.62, 0.63, 0.65),
    "leaf": (0.2, 0.5, 0.18),
    "pot": (0.62, 0.33, 0.22),
    "glass": (0.7, 0.82, 0.88),
    "canvas": (0.8, 0.72, 0.55),
}
_DEFAULT_MAIN = {  # colour of the main part when an object has no colour
    "bed": (0.55, 0.6, 0.75),
    "plant": (0.2, 0.5, 0.18),
    "toilet": (0.95, 0.95, 0.95),
    "washbasin": (0.95, 0.95, 0.95),
    "bathtub": (0.95, 0.95, 0.95),
    "shower": (0.85, 0.88, 0.9),
    "fridge": (0.9, 0.9, 0.9),
    "stove": (0.85, 0.85, 0.85),
    "washing machine": (0.93, 0.93, 0.93),
    "tv": (0.1, 0.1, 0.1),
    "car": (0.6, 0.1, 0.1),
    "rug": (0.6, 0.3, 0.25),
}


def _legs(top_z: float, inset: float = 0.06, r: float = 0.04):
    for sx in (-1, 1):
        for sy in (-1, 1):
            c = (sx * (0.5 - inset), sy * (0.5 - inset), top_z / 2)
            yield cylinder(c, r, top_z / 2, segments=6)


def _table(b: MeshBuilder, m: int, legs: int) -> None:
    b.add(box((-0.5, -0.5, 0.93), (0.5, 0.5, 1.0)), m)
    for part in _legs(0.93):
        b.add(part, legs)


def _recipe(b: MeshBuilder, category: str, main: int) -> None:
    """Parts of a category in the canonical frame (front +x, up +z, unit box)."""
    mat = {name: b.material(name, rgb) for name, rgb in _FIXED.items()}
    if not (_furniture_parts(b, mat, category, main) or _fixture_parts(b, mat, category, main)):
        b.add(box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0)), main)


def _furniture_parts(b: MeshBuilder, mat: dict[str, int], category: str, main: int) -> bool:
    """Seating, beds, tables, storage, lamps and plants; False for other categories."""
    add = b.add
    if category == "bed":
        add(box((-0.5, -0.5, 0.0), (0.5, 0.5, 0.3)), mat["wood"])
        add(box((-0.46, -0.48, 0.3), (0.5, 0.48, 0.5)), mat["white"])
        add(box((-0.2, -0.49, 0.3), (0.5, 0.49, 0.53)), main)  # duvet
        add(box((-0.44, -0.4, 0.5), (-0.28, 0.4, 0.6)), mat["white"])  # pillow
        add(box((-0.5, -0.5, 0.0), (-0.45, 0.5, 1.0)), mat["wood"])  # headboard
        return True
    if category in ("sofa", "armchair"):
        add(box((-0.5, -0.5, 0.1), (0.5, 0.5, 0.45)), main)
        add(box((-0.5, -0.5, 0.1), (-0.22, 0.5, 1.0)), main)
        for s in (-1, 1):
            add(box((-0.5, min(s * 0.5, s * 0.38), 0.1), (0.5, max(s * 0.5, s * 0.38), 0.65)), main)
        for part in _legs(0.1, inset=0.08, r=0.03):
            add(part, mat["dark"])
        return True
    if category == "chair":
        add(box((-0.5, -0.5, 0.45), (0.5, 0.5, 0.52)), main)
        add(box((-0.5, -0.5, 0.52), (-0.4, 0.5, 1.0)), main)
        for part in _legs(0.45, inset=0.07, r=0.035):
            add(part, mat["wood"])
        return True
    if category in ("dining table", "coffee table"):
        _table(b, main, mat["wood"] if category == "coffee table" else mat["dark"])
        return True
    if category == "desk":
        add(box((-0.5, -0.5, 0.93), (0.5, 0.5, 1.0)), main)
        add(box((-0.45, 0.2, 0.0), (0.45, 0.5, 0.93)), main)  # drawer block
        add(box((-0.45, -0.5, 0.0), (0.45, -0.45, 0.93)), main)  # side panel
        return True
    if category == "tv":
        add(box((-0.5, -0.5, 0.0), (0.35, 0.5, 1.0)), main)
        add(box((0.35, -0.46, 0.06), (0.5, 0.46, 0.94)), b.material("screen", (0.03, 0.03, 0.04), "screen"))
        return True
    if category == "lamp":
        add(cylinder((0, 0, 0.02), 0.3, 0.02), mat["metal"])
        add(cylinder((0, 0, 0.4), 0.04, 0.38, segments=6), mat["metal"])
        add(cylinder((0, 0, 0.86), 0.5, 0.14), b.material("shade", (0.95, 0.9, 0.75), "light"))
        return True
    if category == "plant":
        add(cylinder((0, 0, 0.15), 0.3, 0.15), mat["pot"])
        add(cylinder((0, 0, 0.62), 0.5, 0.32, segments=10), main)
        add(cylinder((0, 0, 0.9), 0.32, 0.1, segments=10), main)
        return True
    if category in ("bookshelf", "shelf"):
        add(box((-0.5, -0.5, 0.0), (-0.4, 0.5, 1.0)), main)  # back
        for s in (-1, 1):
            add(box((-0.5, min(s * 0.5, s * 0.45), 0.0), (0.5, max(s * 0.5, s * 0.45), 1.0)), main)
        for z in (0.0, 0.25, 0.5, 0.75, 0.96):
            add(box((-0.4, -0.45, z), (0.5, 0.45, z + 0.04)), main)
        if category == "bookshelf":
            for k, z in enumerate((0.04, 0.29, 0.54, 0.79)):
                lo, hi = -0.42 + 0.05 * (k % 2), 0.4 - 0.07 * (k % 3)
                add(box((-0.38, lo, z), (0.25, hi, z + 0.17)), mat["dark"] if k % 2 else mat["pot"])
        return True
    if category in ("wardrobe", "nightstand", "kitchen cabinet", "fridge"):
        add(box((-0.5, -0.5, 0.0), (0.47, 0.5, 1.0)), main)
        if category == "kitchen cabinet":
            add(box((-0.5, -0.5, 0.94), (0.5, 0.5, 1.0)), mat["dark"])
        splits = {
            "wardrobe": [(0.0, 0.02, 0.98)],
            "fridge": [],
            "nightstand": [],
            "kitchen cabinet": [(0.0, 0.04, 0.9)],
        }
        for y, z0, z1 in splits[category]:
            add(box((0.47, y - 0.008, z0), (0.5, y + 0.008, z1)), mat["dark"])
        if category in ("nightstand", "fridge"):
            z = 0.6 if category == "fridge" else 0.5
            add(box((0.47, -0.48, z - 0.01), (0.5, 0.48, z + 0.01)), mat["dark"])
        add(box((0.47, 0.06, 0.45), (0.5, 0.1, 0.65)), mat["metal"])  # handle
        return True
    return False


def _fixture_parts(b: MeshBuilder, mat: dict[str, int], category: str, main: int) -> bool:
    """Bathroom, kitchen and gym fixtures, cars, paintings and rugs; False for other categories."""
    add = b.add
    if category == "toilet":
        add(box((-0.5, -0.4, 0.45), (-0.2, 0.4, 1.0)), main)  # tank
        add(cylinder((0.12, 0, 0.25), (0.38, 0.34), 0.25), main)
        add(cylinder((0.12, 0, 0.52), (0.38, 0.34), 0.02), mat["white"])
        return True
    if category == "washbasin":
        add(cylinder((-0.1, 0, 0.4), 0.16, 0.4), main)
        add(box((-0.5, -0.5, 0.8), (0.5, 0.5, 1.0)), main)
        add(box((-0.3, -0.35, 0.99), (0.35, 0.35, 1.0)), mat["metal"])
        return True
    if category == "bathtub":
        add(box((-0.5, -0.5, 0.0), (0.5, 0.5, 0.1)), main)
        for lo, hi in (
            ((-0.5, -0.5), (0.5, -0.42)),
            ((-0.5, 0.42), (0.5, 0.5)),
            ((-0.5, -0.5), (-0.45, 0.5)),
            ((0.45, -0.5), (0.5, 0.5)),
        ):
            add(box((*lo, 0.0), (*hi, 1.0)), main)
        return True
    if category == "shower":
        add(box((-0.5, -0.5, 0.0), (0.5, 0.5, 0.05)), main)
        add(box((0.48, -0.5, 0.05), (0.5, 0.5, 1.0)), mat["glass"])
        add(box((-0.5, 0.48, 0.05), (0.5, 0.5, 1.0)), mat["glass"])
        add(cylinder((-0.45, 0, 0.55), 0.02, 0.45, segments=6), mat["metal"])
        add(cylinder((-0.4, 0, 0.95), 0.08, 0.02, segments=8), mat["metal"])
        return True
    if category == "stove":
        add(box((-0.5, -0.5, 0.0), (0.49, 0.5, 0.95)), main)
        add(box((-0.5, -0.5, 0.95), (0.5, 0.5, 1.0)), mat["dark"])
        add(box((0.49, -0.35, 0.2), (0.5, 0.35, 0.7)), mat["dark"])  # oven door
        return True
    if category == "washing machine":
        add(box((-0.5, -0.5, 0.0), (0.47, 0.5, 1.0)), main)
        add(cylinder((0.485, 0, 0.5), 0.3, 0.015, axis=0), mat["dark"])
        return True
    if category == "treadmill":
        add(box((-0.5, -0.5, 0.0), (0.5, 0.5, 0.12)), mat["dark"])
        add(box((-0.45, -0.4, 0.12), (0.45, 0.4, 0.14)), main)
        for s in (-1, 1):
            add(box((0.35, s * 0.46 - 0.04, 0.0), (0.42, s * 0.46 + 0.04, 0.9)), mat["metal"])
        add(box((0.3, -0.5, 0.85), (0.5, 0.5, 1.0)), main)
        return True
    if category == "exercise bike":
        add(box((-0.5, -0.1, 0.0), (0.5, 0.1, 0.08)), mat["dark"])
        add(box((-0.15, -0.08, 0.08), (0.05, 0.08, 0.65)), main)
        add(box((-0.3, -0.2, 0.62), (0.0, 0.2, 0.7)), mat["dark"])  # saddle
        add(box((0.25, -0.06, 0.08), (0.35, 0.06, 0.95)), main)
        add(box((0.2, -0.5, 0.9), (0.4, 0.5, 1.0)), mat["dark"])  # handlebar
        add(cylinder((0.25, 0, 0.3), 0.22, 0.06, axis=1), main)
        return True
    if category == "car":
        add(box((-0.5, -0.5, 0.15), (0.5, 0.5, 0.55)), main)
        add(box((-0.3, -0.44, 0.55), (0.22, 0.44, 1.0)), mat["glass"])
        for sx in (-0.32, 0.32):
            for sy in (-0.44, 0.44):
                add(cylinder((sx, sy, 0.18), 0.18, 0.06, axis=1), mat["dark"])
        return True
    if category == "painting":
        add(box((-0.5, -0.5, 0.0), (0.3, 0.5, 1.0)), mat["wood"])
        add(box((0.3, -0.44, 0.06), (0.5, 0.44, 0.94)), main)
        return True
    if category == "rug":
        add(box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0)), main)
        return True
    return False


_PRIMITIVE_CACHE: dict[str, Mesh] = {}


def primitive_mesh(category: str) -> Mesh:
    """The primitive (boxes and cylinders) model of a category in the canonical frame."""
    if category not in _PRIMITIVE_CACHE:
        b = MeshBuilder()
        main = b.material("main", _DEFAULT_MAIN.get(category, (0.55, 0.45, 0.35)), "main")
        _recipe(b, category, main)
        _PRIMITIVE_CACHE[category] = b.build()
    return _PRIMITIVE_CACHE[category]


# ----------------------------------------------------------------------------- curated assets

ASSETS_ENV = "FASTEQA_ASSETS"


def assets_dir() -> Path | None:
    """The folder holding ``manifest.json``: $FASTEQA_ASSETS, else the repository's ``assets/``
    (found from a source checkout or an editable install); None when neither exists."""
    env = os.environ.get(ASSETS_ENV)
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parents[4] / "assets")
    for c in candidates:
        if (c / "manifest.json").is_file():
            return c
    return None


@functools.lru_cache(maxsize=4)
def _manifest(folder: str | None) -> dict:
    if folder is None:
        return {}
    path = Path(folder) / "manifest.json"
    try:
        return json.loads(path.read_text(encoding="utf-8")).get("models", {})
    except (OSError, ValueError) as e:
        raise SceneError(f"cannot read the asset manifest {path}: {e}") from e


def manifest() -> dict:
    """key -> manifest record (category, name, creator, license, file, materials, ...)."""
    folder = assets_dir()
    if folder is None:
        _warn_missing()
    return _manifest(None if folder is None else str(folder))


@functools.cache
def _warn_missing() -> None:
    warnings.warn(
        f"no furniture assets found (set ${ASSETS_ENV} to a folder with manifest.json); "
        "furnished houses are drawn with primitive shapes",
        RuntimeWarning,
        stacklevel=3,
    )


def model_keys(category: str) -> tuple[str, ...]:
    """Asset keys available for ``category`` (a name of scene.OBJECT_CATEGORIES), sorted; () when none."""
    return tuple(sorted(k for k, m in manifest().items() if m.get("category") == category))


def load_model(key: str) -> Mesh:
    """Load the asset model ``key`` (see ``model_keys``) as a canonical-frame ``Mesh`` (cached)."""
    folder = assets_dir()
    if key not in manifest():
        where = folder if folder is not None else f"no assets folder (set ${ASSETS_ENV})"
        raise SceneError(f"unknown asset model {key!r} ({where})")
    return _load(str(folder), key)


@functools.lru_cache(maxsize=256)
def _load(folder: str, key: str) -> Mesh:
    rec = _manifest(folder)[key]
    root = Path(folder)
    try:
        with np.load(root / rec["file"]) as z:
            arrays = {k: z[k] for k in ("positions", "normals", "uvs", "faces", "vertex_material")}
        materials = []
        for m in rec["materials"]:
            tex = None
            if m.get("texture"):
                with Image.open(root / m["texture"]) as img:
                    tex = np.asarray(img.convert("RGB"), dtype=np.uint8)
                tex.setflags(write=False)
            role = m.get("role", "other")
            if role not in ROLES:
                raise SceneError(f"asset {key!r}: unknown material role {role!r}")
            materials.append(Material(m["name"], tuple(float(c) for c in m["color"]), role, tex))
    except (OSError, KeyError, ValueError) as e:
        raise SceneError(f"cannot load asset model {key!r} from {root}: {e}") from e
    normals = arrays["normals"].astype(np.float32) / 127.0
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-6)
    mesh = Mesh(
        positions=arrays["positions"].astype(np.float32),
        normals=normals,
        uvs=arrays["uvs"].astype(np.float32),
        faces=arrays["faces"].astype(np.int32),
        vertex_material=arrays["vertex_material"].astype(np.int32),
        materials=tuple(materials),
    )
    n_vert = len(mesh.positions)
    if mesh.faces.size and (mesh.faces.min() < 0 or mesh.faces.max() >= n_vert):
        raise SceneError(f"asset {key!r}: face indices out of range")
    if mesh.vertex_material.size and mesh.vertex_material.max() >= len(materials):
        raise SceneError(f"asset {key!r}: material index out of range")
    for a in (mesh.positions, mesh.normals, mesh.uvs, mesh.faces, mesh.vertex_material):
        a.setflags(write=False)
    return mesh
