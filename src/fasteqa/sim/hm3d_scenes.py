"""Where an HM3D scene's files are: the folder layouts the benchmarks and the HM3D downloads use.

``resolve_hm3d_scene`` finds a scene as a benchmark names it; ``HM3DScene`` lists its files. No
habitat-sim import here: the runner checks every scene of a benchmark before it starts.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from fasteqa.errors import SceneError

HM3D_SPLITS = ("train", "val", "minival")
DATASET_CONFIG = "hm3d_annotated_basis.scene_dataset_config.json"
_HM3D_DIR = re.compile(r"^\d{5}-[A-Za-z0-9]+$")


@dataclass(frozen=True)
class HM3DScene:
    """The files of one HM3D scene: ``<root>/<split>/<name>/<hm3d_id>.basis.glb`` and neighbours."""

    name: str  # "00797-99ML7CGPqsQ"
    hm3d_id: str  # "99ML7CGPqsQ"
    split: str
    glb_path: Path
    navmesh_path: Path
    semantic_path: Path | None  # <id>.semantic.glb (with .semantic.txt) when annotated
    dataset_config: Path | None  # <root>/hm3d_annotated_basis.scene_dataset_config.json


def resolve_hm3d_scene(scene_id: str, hm3d_root: str | Path, split: str | None = None) -> HM3DScene:
    """Find a scene as the benchmarks name it: "00797-99ML7CGPqsQ" (HM-EQA, A-EQA),
    "hm3d/train/00006-HkseAnWCgqk" (EXPRESS-Bench), "hm3d-v0/000-hm3d-BFRyYbPCCPE" (OpenEQA
    episode histories: matched by the HM3D id). Splits searched: ``split``, else the one in the id,
    else train, val, minival; a split folder may also be named ``hm3d-<split>-habitat-v0.2``.
    Raises SceneError naming the paths tried."""
    root = Path(hm3d_root).expanduser()
    sid = scene_id.removeprefix("habitat:").strip().rstrip("/")
    parts = [p for p in sid.split("/") if p]
    if not parts:
        raise SceneError(f"empty habitat scene id {scene_id!r}")
    last = parts[-1]
    if last.endswith(".basis.glb"):  # a path to the mesh itself, absolute or under the root
        glb = Path(sid) if Path(sid).is_absolute() else root / sid
        if not glb.is_file():
            raise SceneError(f"HM3D scene {scene_id!r} not found: tried {glb}")
        return _scene_files(root, glb, glb.parent.parent.name)
    hm3d_id = last.split("-")[-1]
    hinted = next((p for p in reversed(parts[:-1]) if p in HM3D_SPLITS), None)
    splits = (split,) if split else tuple(s for s in dict.fromkeys((hinted, *HM3D_SPLITS)) if s)
    tried: list[str] = []
    for sp in splits:
        for split_dir in (root / sp, root / f"hm3d-{sp}-habitat-v0.2"):
            if _HM3D_DIR.match(last):
                candidates = [split_dir / last]
                tried.append(str(split_dir / last / f"{hm3d_id}.basis.glb"))
            else:
                candidates = sorted(split_dir.glob(f"*-{hm3d_id}")) if split_dir.is_dir() else []
                tried.append(str(split_dir / f"*-{hm3d_id}" / f"{hm3d_id}.basis.glb"))
            for scene_dir in candidates:
                glb = scene_dir / f"{hm3d_id}.basis.glb"
                if glb.is_file():
                    return _scene_files(root, glb, sp)
    raise SceneError(f"HM3D scene {scene_id!r} not found under {root}; tried: {', '.join(tried)}")


def _scene_files(root: Path, glb: Path, split: str) -> HM3DScene:
    hm3d_id = glb.name.removesuffix(".basis.glb")
    sem = glb.with_name(f"{hm3d_id}.semantic.glb")
    has_sem = sem.is_file() and sem.with_suffix(".txt").is_file()
    cfg = root / DATASET_CONFIG
    return HM3DScene(
        name=glb.parent.name, hm3d_id=hm3d_id, split=split, glb_path=glb,
        navmesh_path=glb.with_name(f"{hm3d_id}.basis.navmesh"),
        semantic_path=sem if has_sem else None,
        dataset_config=cfg if cfg.is_file() else None,
    )
