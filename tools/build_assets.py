"""Rebuild assets/ (the furniture models of the procedural houses) from the Sweet Home 3D catalogue.

Reads the Debian package ``sweethome3d-furniture`` (``apt-get install sweethome3d-furniture``): each
``*.sh3f`` library is a zip with OBJ/MTL models, textures and a ``PluginFurnitureCatalog.properties``
listing every model with its creator and size; the licence is the library's. For each curated model
(``assets/selection.json``) the tool triangulates the OBJ, applies the catalogue's model rotation, maps it
to the canonical frame of ``fasteqa.sim.procedural.mesh`` (unit box, front +x, up +z), decimates it
(fast-simplification, quadric error) to a few thousand triangles, recomputes normals with a
crease angle, downsizes textures and writes ``assets/models/KEY.npz``, ``assets/textures/*.png``,
``assets/manifest.json`` and ``assets/ATTRIBUTION.md``.

Examples:
    python tools/build_assets.py                       # all curated models into ./assets
    python tools/build_assets.py --only bed_bs0_bed2 tv_bs0_led --out build/assets
    python tools/build_assets.py --catalog sh3d_indoor_catalog.json  # cross-check licences
"""

from __future__ import annotations

import argparse
import io
import json
import re
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
DEFAULT_FURNITURE = Path("/usr/share/sweethome3d/furniture")  # where the Debian package installs
MANIFEST_VERSION = 1

LICENSES = {
    "CC0": (
        "Creative Commons CC0 1.0 Universal (public domain dedication)",
        "https://creativecommons.org/publicdomain/zero/1.0/legalcode",
    ),
    "CC-BY-3.0": (
        "Creative Commons Attribution 3.0",
        "https://creativecommons.org/licenses/by/3.0/legalcode",
    ),
}
CREASE_COS = float(np.cos(np.radians(40.0)))
SMALL_PART = 300  # material groups with at most this many triangles are not decimated
MIN_OPACITY = 0.6  # materials more transparent than this (glass) are left out: we draw opaque only


# ----------------------------------------------------------------------------- catalogue


def parse_properties(text: str) -> dict[str, str]:
    """A Java .properties file (ISO-8859-1, \\uXXXX escapes, backslash continuations) -> dict."""
    out: dict[str, str] = {}
    logical, buf = [], ""
    for raw in text.splitlines():
        line = raw.lstrip()
        if not buf and (not line or line[0] in "#!"):
            continue
        if line.endswith("\\") and not line.endswith("\\\\"):
            buf += line[:-1]
            continue
        logical.append(buf + line)
        buf = ""
    for line in logical:
        k, sep, v = line.partition("=")
        if not sep:
            continue
        v = v.strip().encode("latin-1", "backslashreplace").decode("unicode_escape")
        out[k.strip()] = v
    return out


def catalog_entries(lib: zipfile.ZipFile) -> list[dict[str, str]]:
    """One dict per model of a library: the keys of ``name#N`` etc. without the ``#N``."""
    props = parse_properties(lib.read("PluginFurnitureCatalog.properties").decode("latin-1"))
    entries: dict[str, dict[str, str]] = {}
    for k, v in props.items():
        name, sep, idx = k.partition("#")
        if sep and idx.isdigit():
            entries.setdefault(idx, {})[name] = v
    return [e for _, e in sorted(entries.items(), key=lambda kv: int(kv[0])) if "model" in e]


def library_license(lib: zipfile.ZipFile) -> tuple[str, str]:
    """(short licence id, the library's licence notice) from its catalogue header."""
    props = parse_properties(lib.read("PluginFurnitureCatalog.properties").decode("latin-1"))
    notice = props.get("license", "")
    low = notice.lower()
    if "public domain" in low or "cc-0" in low or "cc0" in low:
        return "CC0", notice
    if "attribution 3.0" in low:
        return "CC-BY-3.0", notice
    raise ValueError(f"unsupported licence {notice!r} in {lib.filename}")


# ----------------------------------------------------------------------------- OBJ / MTL


def parse_mtl(text: str) -> dict[str, dict]:
    mats: dict[str, dict] = {}
    cur: dict | None = None
    for line in text.splitlines():
        parts = line.strip().split(None, 1)
        if not parts:
            continue
        tag, rest = parts[0], (parts[1] if len(parts) > 1 else "")
        if tag == "newmtl":
            cur = mats.setdefault(rest.strip(), {"Kd": (0.8, 0.8, 0.8), "d": 1.0, "map_Kd": None})
        elif cur is None:
            continue
        elif tag == "Kd":
            cur["Kd"] = tuple(float(x) for x in rest.split()[:3])
        elif tag == "d":
            cur["d"] = float(rest.split()[0])
        elif tag == "Tr":
            cur["d"] = 1.0 - float(rest.split()[0])
        elif tag == "map_Kd":
            cur["map_Kd"] = rest.split()[-1]
    return mats


def parse_obj(text: str):
    """(positions (V,3), uvs (T,2), normals (N,3), {material: (F,3,3) corners (v,t,n), -1 = none})."""
    v, vt, vn = [], [], []
    groups: dict[str, list] = {}
    cur = groups.setdefault("default", [])
    for line in text.splitlines():
        if line.startswith("v "):
            v.append(line.split()[1:4])
        elif line.startswith("vt "):
            vt.append((line.split()[1:3] + ["0"])[:2])
        elif line.startswith("vn "):
            vn.append(line.split()[1:4])
        elif line.startswith("usemtl"):
            cur = groups.setdefault(line.split(None, 1)[1].strip() if " " in line else "default", [])
        elif line.startswith("f "):
            corners = []
            for c in line.split()[1:]:
                idx = (c.split("/") + ["", ""])[:3]
                sizes = (len(v), len(vt), len(vn))
                corners.append(
                    [
                        (int(i) - 1 if int(i) > 0 else n + int(i)) if i else -1
                        for i, n in zip(idx, sizes, strict=True)
                    ]
                )
            for k in range(1, len(corners) - 1):  # fan
                cur.append((corners[0], corners[k], corners[k + 1]))
    to = lambda a, w: np.asarray(a, np.float64).reshape(-1, w)  # noqa: E731
    return to(v, 3), to(vt, 2), to(vn, 3), {k: np.asarray(g, np.int64) for k, g in groups.items() if g}


def read_texture(lib: zipfile.ZipFile, name: str, max_px: int):
    """The texture image resized to fit max_px (RGB), or None when it is missing."""
    try:
        img = Image.open(io.BytesIO(lib.read(name))).convert("RGB")
    except KeyError:
        return None
    scale = min(1.0, max_px / max(img.size))
    size = (max(4, round(img.size[0] * scale)), max(4, round(img.size[1] * scale)))
    return img.resize(size, Image.Resampling.LANCZOS)


# ----------------------------------------------------------------------------- geometry


def _crease_normals(P: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Per-corner normals (F, 3, 3): area-weighted average over adjacent faces within the crease angle."""
    fn = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    unit = fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-20)
    order = np.argsort(F.ravel(), kind="stable")
    verts = F.ravel()[order]
    starts = np.searchsorted(verts, np.arange(len(P)))
    ends = np.searchsorted(verts, np.arange(len(P)), side="right")
    out = np.repeat(unit[:, None, :], 3, axis=1).copy()
    for vi in np.unique(verts):
        faces = order[starts[vi] : ends[vi]] // 3
        if len(faces) < 2:
            continue
        sim = unit[faces] @ unit[faces].T > CREASE_COS
        acc = sim.astype(np.float64) @ fn[faces]
        acc /= np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-20)
        for f, n in zip(faces, acc, strict=True):
            out[f, F[f] == vi] = n
    return out


def _cluster(P: np.ndarray, F: np.ndarray, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering decimation: snap to ever coarser grids until at most ``target`` faces."""
    size = float(np.max(P.max(0) - P.min(0))) or 1.0
    for k in (256, 192, 128, 96, 64, 48, 32, 24, 16, 12, 8):
        cells = np.floor((P - P.min(0)) / (size / k)).astype(np.int64)
        _, rep, inv = np.unique(cells, axis=0, return_index=True, return_inverse=True)
        inv = inv.ravel()
        sums = np.zeros((len(rep), 3))
        np.add.at(sums, inv, P)
        P2 = sums / np.bincount(inv, minlength=len(rep))[:, None]
        F2 = inv[F]
        F2 = F2[(F2[:, 0] != F2[:, 1]) & (F2[:, 1] != F2[:, 2]) & (F2[:, 0] != F2[:, 2])]
        _, first = np.unique(np.sort(F2, axis=1), axis=0, return_index=True)
        F2 = F2[np.sort(first)]
        if len(F2) <= target:
            break
    return P2, F2


def _decimate(P: np.ndarray, F: np.ndarray, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation to ``target`` faces; vertex clustering where that cannot get there
    (models made of many small closed parts)."""
    if len(F) <= target:
        return P, F
    import fast_simplification

    P2, F2 = fast_simplification.simplify(P.astype(np.float32), F.astype(np.int64), target_count=int(target))
    P2, F2 = P2.astype(np.float64), F2.astype(np.int64)
    if len(F2) > 1.5 * target:
        P2, F2 = _cluster(P2, F2, target)
    return P2, F2


def build_mesh(lib: zipfile.ZipFile, entry: dict, roles: dict[str, str], max_triangles: int) -> dict:
    """Canonical-frame mesh arrays and materials of one catalogue entry."""
    model_path = entry["model"].lstrip("/")
    folder = model_path.rsplit("/", 1)[0] + "/" if "/" in model_path else ""
    pos, uv, nrm, groups = parse_obj(lib.read(model_path).decode("latin-1"))
    mtl: dict[str, dict] = {}
    for line in lib.read(model_path).decode("latin-1").splitlines():
        if line.startswith("mtllib"):
            for name in line.split()[1:]:
                if folder + name in lib.namelist():
                    mtl.update(parse_mtl(lib.read(folder + name).decode("latin-1")))
    if "modelRotation" in entry:
        R = np.asarray([float(x) for x in entry["modelRotation"].split()]).reshape(3, 3)
        pos = pos @ R.T
    # OBJ (x right, y up, front toward +z) -> canonical (front +x, up +z): (x, y, z)_c = (z, x, y)_obj
    pos = pos[:, [2, 0, 1]]
    keep = {k: g for k, g in groups.items() if mtl.get(k, {}).get("d", 1.0) >= MIN_OPACITY}
    n_src = sum(len(g) for g in groups.values())
    n_keep = max(1, sum(len(g) for g in keep.values()))
    parts = []  # (material name, mtl record, decimated positions, faces, vertex uvs, corner normals)
    for name, g in keep.items():
        m = mtl.get(name, {"Kd": (0.8, 0.8, 0.8), "map_Kd": None})
        vids, inv = np.unique(g[:, :, 0], return_inverse=True)
        P, F = pos[vids], inv.reshape(-1, 3)
        first_corner = np.zeros(len(vids), np.int64)
        first_corner[inv.ravel()[::-1]] = np.arange(inv.size)[::-1]
        corner_t = g[:, :, 1].ravel()
        vert_uv = (
            uv[corner_t[first_corner]] if m.get("map_Kd") and len(uv) and np.all(corner_t >= 0) else None
        )
        # small parts (screens, handles) stay intact; large ones share the triangle budget
        target = len(g) if len(g) <= SMALL_PART else max(SMALL_PART, round(max_triangles * len(g) / n_keep))
        P2, F2 = _decimate(P, F, target)
        area2 = np.linalg.norm(np.cross(P2[F2[:, 1]] - P2[F2[:, 0]], P2[F2[:, 2]] - P2[F2[:, 0]]), axis=1)
        F2 = F2[area2 > 1e-12]
        if len(F2) == 0:
            continue
        if vert_uv is not None:
            from scipy.spatial import cKDTree

            uv2 = vert_uv[cKDTree(P).query(P2)[1]]
        else:
            uv2 = np.zeros((len(P2), 2))
        parts.append((name, m, P2, F2, uv2, _crease_normals(P2, F2)))
    used = np.concatenate([P2[np.unique(F2)] for _, _, P2, F2, _, _ in parts])
    lo, hi = used.min(0), used.max(0)  # fit after decimation: the model fills its box exactly
    extent = np.maximum(hi - lo, 1e-9)
    out_p, out_n, out_uv, out_f, out_m, materials, areas = [], [], [], [], [], [], []
    n_out = 0
    for name, m, P2, F2, uv2, N in parts:
        # corners -> canonical unit box, normals by the inverse-transpose of the scaling
        cp = (P2[F2].reshape(-1, 3) - lo) / extent - np.array([0.5, 0.5, 0.0])
        cn = N.reshape(-1, 3) * extent
        cn /= np.maximum(np.linalg.norm(cn, axis=1, keepdims=True), 1e-20)
        rows = np.column_stack([np.round(cp, 4), np.round(cn, 2), np.round(uv2[F2].reshape(-1, 2), 4)])
        uniq, idx = np.unique(rows, axis=0, return_inverse=True)
        f = idx.reshape(-1, 3)
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]  # collapsed by rounding
        out_p.append(uniq[:, :3])
        out_n.append(uniq[:, 3:6])
        out_uv.append(uniq[:, 6:8])
        out_f.append(f + n_out)
        out_m.append(np.full(len(uniq), len(materials)))
        n_out += len(uniq)
        tri = P2[F2]
        areas.append(
            float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
        )
        role = next((r for r, pattern in roles.items() if re.search(pattern, name, re.I)), "other")
        tex = m.get("map_Kd")
        materials.append(
            {"name": name, "color": m["Kd"], "texture": (folder + tex) if tex else None, "role": role}
        )
    others = [i for i, m in enumerate(materials) if m["role"] == "other"]
    if others and not any(m["role"] == "main" for m in materials):  # the largest one takes the colour
        materials[max(others, key=lambda i: areas[i])]["role"] = "main"
    if "light" in roles and not any(m["role"] == "light" for m in materials):  # no shade found by name
        main = next(i for i, m in enumerate(materials) if m["role"] == "main")
        materials[main]["role"] = "light"
        rest = [i for i in others if i != main]
        if rest:
            materials[max(rest, key=lambda i: areas[i])]["role"] = "main"
    return {
        "positions": np.concatenate(out_p),
        "normals": np.concatenate(out_n),
        "uvs": np.concatenate(out_uv),
        "faces": np.concatenate(out_f),
        "vertex_material": np.concatenate(out_m),
        "materials": materials,
        "source_triangles": n_src,
    }


DEFAULT_SELECTION = REPO / "assets" / "selection.json"


def load_selection(path: Path) -> dict[str, tuple[str, str, str, dict[str, str]]]:
    """key -> (library file, model path in the library, category, {role: material-name regex})."""
    models = json.loads(path.read_text(encoding="utf-8"))["models"]
    return {k: (m["library"], m["model"], m["category"], m.get("roles", {})) for k, m in models.items()}


def build_one(
    key: str,
    lib: zipfile.ZipFile,
    entry: dict,
    category: str,
    roles: dict,
    out: Path,
    max_triangles: int,
    texture_px: int,
) -> dict:
    """Convert one catalogue entry; write its npz and textures; return its manifest record."""
    mesh = build_mesh(lib, entry, roles, max_triangles)
    materials = []
    for i, m in enumerate(mesh["materials"]):
        tex_name = None
        if m["texture"] is not None:
            img = read_texture(lib, m["texture"], texture_px)
            if img is not None:
                tex_name = f"textures/{key}_{i}.png"
                buf = io.BytesIO()
                img.save(buf, format="PNG", optimize=True)
                (out / tex_name).write_bytes(buf.getvalue())
        materials.append(
            {
                "name": m["name"],
                "color": [round(float(c), 4) for c in m["color"]],
                "role": m["role"],
                "texture": tex_name,
            }
        )
    n_vert = len(mesh["positions"])
    np.savez_compressed(
        out / "models" / f"{key}.npz",
        positions=mesh["positions"].astype(np.float16),
        normals=np.round(mesh["normals"] * 127).astype(np.int8),
        uvs=mesh["uvs"].astype(np.float32 if np.abs(mesh["uvs"]).max(initial=0) > 64 else np.float16),
        faces=mesh["faces"].astype(np.uint16 if n_vert < 65536 else np.uint32),
        vertex_material=mesh["vertex_material"].astype(np.uint8),
    )
    return {
        "category": category,
        "name": entry["name"],
        "creator": entry.get("creator", "unknown"),
        "library": lib.filename and Path(lib.filename).name,
        "source_model": entry["model"].lstrip("/"),
        "catalog_id": entry.get("id"),
        "size_cm": [float(entry["width"]), float(entry["depth"]), float(entry["height"])],
        "source_triangles": int(mesh["source_triangles"]),
        "triangles": int(len(mesh["faces"])),
        "file": f"models/{key}.npz",
        "materials": materials,
    }


def write_attribution(out: Path, models: dict, libraries: dict) -> None:
    lines = [
        "# Furniture models: attribution",
        "",
        "The models in this folder are decimated conversions (with downscaled textures) of models from the",
        "Sweet Home 3D furniture libraries (Debian package `sweethome3d-furniture`), rebuilt by",
        "`tools/build_assets.py`. Licences:",
        "",
    ]
    for lic, (title, url) in LICENSES.items():
        lines.append(f"- **{lic}**: {title}, <{url}>")
    lines += ["", "Library licence notices as shipped in each library (full notices in `licenses/`):", ""]
    for name, notice in sorted(libraries.items()):
        lines.append(f"- `{name}`: {notice} (`licenses/{Path(name).stem}.txt`)")
    lines += ["", "| key | model | creator | licence | library | source file |", "|---|---|---|---|---|---|"]
    for key, m in sorted(models.items()):
        lines.append(
            f"| {key} | {m['name']} | {m['creator']} | {m['license']} | {m['library']} | "
            f"{m['source_model']} |"
        )
    lines += ["", "Models under CC-BY-3.0 were modified (decimated, re-normalised, textures resized)."]
    (out / "ATTRIBUTION.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def cross_check(catalog_path: Path, models: dict) -> list[str]:
    """Differences between our licence/creator and a catalogue JSON (list of {model, license, creator})."""
    rows = {r["model"]: r for r in json.loads(catalog_path.read_text(encoding="utf-8"))}
    problems = []
    for key, m in models.items():
        r = rows.get(m["source_model"])
        if r is None:
            problems.append(f"{key}: {m['source_model']} not in {catalog_path.name}")
        elif (
            r.get("license", "").split("-")[0] != m["license"].split("-")[0]
            or r.get("creator") != m["creator"]
        ):
            problems.append(
                f"{key}: catalogue says {r.get('license')}/{r.get('creator')}, "
                f"library says {m['license']}/{m['creator']}"
            )
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="\n".join(__doc__.split("Examples:")[1:]),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--furniture-dir",
        type=Path,
        default=DEFAULT_FURNITURE,
        help="folder with the *.sh3f libraries (default: the Debian package's)",
    )
    ap.add_argument("--out", type=Path, default=REPO / "assets", help="output folder (default: assets/)")
    ap.add_argument(
        "--selection",
        type=Path,
        default=DEFAULT_SELECTION,
        help="JSON of the models to build (default: assets/selection.json)",
    )
    ap.add_argument("--only", nargs="+", metavar="KEY", help="build only these keys (others are kept)")
    ap.add_argument("--max-triangles", type=int, default=2500, help="decimation target per model")
    ap.add_argument("--texture-px", type=int, default=128, help="largest texture side after resizing")
    ap.add_argument("--catalog", type=Path, help="optional catalogue JSON to cross-check licences with")
    args = ap.parse_args(argv)
    if not args.furniture_dir.is_dir():
        print(
            f"error: {args.furniture_dir} not found; apt-get install sweethome3d-furniture", file=sys.stderr
        )
        return 2
    try:
        curated = load_selection(args.selection)
    except (OSError, ValueError, KeyError) as e:
        print(f"error: cannot read the selection {args.selection}: {e}", file=sys.stderr)
        return 2
    keys = args.only or list(curated)
    unknown = [k for k in keys if k not in curated]
    if unknown:
        print(f"error: unknown keys {unknown}; valid: {', '.join(curated)}", file=sys.stderr)
        return 2
    out = args.out
    (out / "models").mkdir(parents=True, exist_ok=True)
    (out / "textures").mkdir(parents=True, exist_ok=True)
    manifest_path = out / "manifest.json"
    old = json.loads(manifest_path.read_text()) if (args.only and manifest_path.exists()) else {}
    models = {k: v for k, v in old.get("models", {}).items() if k in curated}
    libraries = dict(old.get("libraries", {}))
    open_libs: dict[str, tuple[zipfile.ZipFile, dict]] = {}
    for n, key in enumerate(keys, 1):
        lib_name, model_path, category, roles = curated[key]
        if lib_name not in open_libs:
            path = args.furniture_dir / lib_name
            if not path.exists():
                print(f"error: {path} missing; apt-get install sweethome3d-furniture", file=sys.stderr)
                return 2
            z = zipfile.ZipFile(path)
            open_libs[lib_name] = (z, {e["model"].lstrip("/"): e for e in catalog_entries(z)})
            libraries[lib_name] = library_license(z)[1]
            if "LICENSE.TXT" in z.namelist():  # the library's licence notice travels with its models
                (out / "licenses").mkdir(exist_ok=True)
                (out / "licenses" / f"{Path(lib_name).stem}.txt").write_bytes(z.read("LICENSE.TXT"))
        z, entries = open_libs[lib_name]
        if model_path not in entries:
            print(f"error: {model_path} not in {lib_name}", file=sys.stderr)
            return 2
        for f in (out / "textures").glob(f"{key}_*.png"):
            f.unlink()
        t0 = time.perf_counter()
        rec = build_one(
            key, z, entries[model_path], category, roles, out, args.max_triangles, args.texture_px
        )
        rec["license"] = library_license(z)[0]
        models[key] = rec
        print(
            f"[{n}/{len(keys)}] {key}: {rec['source_triangles']} -> {rec['triangles']} triangles, "
            f"{rec['license']}, {time.perf_counter() - t0:.1f} s",
            flush=True,
        )
    manifest = {
        "version": MANIFEST_VERSION,
        "frame": "unit box x,y in [-0.5,0.5], z in [0,1], front +x",
        "libraries": libraries,
        "models": dict(sorted(models.items())),
    }
    manifest_path.write_text(json.dumps(manifest, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    write_attribution(out, manifest["models"], libraries)
    total = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    print(f"wrote {len(models)} models to {out} ({total / 1e6:.2f} MB)")
    if args.catalog is not None:
        problems = cross_check(args.catalog, models)
        for p in problems:
            print("catalogue mismatch:", p, file=sys.stderr)
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
