"""An HTML contact sheet of the network's predictions beside the labels (one row per view:
RGB, true category, predicted category, true room type, predicted room type)."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np
from PIL import Image

from fasteqa.perception.learned.metrics import ViewPrediction, upsample
from fasteqa.perception.learned.views import LabelledViews


def _palette(n: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    p = rng.integers(40, 255, size=(n, 3)).astype(np.uint8)
    p[0] = (0, 0, 0)
    return p


def _png(a: np.ndarray, scale: int = 2) -> str:
    img = Image.fromarray(a).resize((a.shape[1] * scale, a.shape[0] * scale), Image.NEAREST)
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def write_contact_sheet(
    path: str | Path, views: LabelledViews, predictions: list[ViewPrediction], classes: dict, n: int = 24
) -> Path:
    path = Path(path)
    cat_pal, room_pal = _palette(len(classes["category"])), _palette(len(classes["room"]))
    rows = []
    for i in np.linspace(0, len(views) - 1, min(n, len(views))).astype(int).tolist():
        shape = views.category.shape[1:]
        pc = upsample(predictions[i].category_map(), shape)
        pr = upsample(predictions[i].room_map(), shape)
        cells = [views.rgb[i], cat_pal[views.category[i]], cat_pal[pc], room_pal[views.room[i]], room_pal[pr]]
        seen = sorted(set(np.unique(views.category[i]).tolist()) | set(np.unique(pc).tolist()) - {0})
        legend = ", ".join(html.escape(classes["category"][c]) for c in seen if c)
        imgs = "".join(f'<td><img src="{_png(c)}"></td>' for c in cells)
        rows.append(
            f"<tr><td>house {int(views.house[i])}<br>view {i}<br><small>{legend}</small></td>{imgs}</tr>"
        )
    head = "".join(f"<th>{h}</th>" for h in ("view", "RGB", "category (truth)", "category (predicted)",
                                            "room (truth)", "room (predicted)"))  # fmt: skip
    path.write_text(
        "<!doctype html><meta charset='utf-8'><title>learned perception: contact sheet</title>"
        "<style>body{font-family:sans-serif}td{vertical-align:top;padding:2px}</style>"
        "<h1>Learned perception: predictions beside the labels</h1>"
        f"<table><tr>{head}</tr>{''.join(rows)}</table>\n"
    )
    return path
