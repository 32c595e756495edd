"""``fasteqa bench info SPEC``: size, categories and scenes of a benchmark."""

from __future__ import annotations

from collections import Counter
from typing import Any

from fasteqa.bench.loaders import load_benchmark, parse_spec, split_named
from fasteqa.types import Question


def questions_info(questions: list[Question]) -> dict[str, Any]:
    """Counts over loaded questions (see ``benchmark_info``)."""
    letters = Counter(q.answer for q in questions if q.is_multiple_choice)
    scenes = Counter(q.scene_id for q in questions)
    return {
        "benchmarks": dict(sorted(Counter(q.benchmark for q in questions).items())),
        "n_questions": len(questions),
        "n_multiple_choice": sum(1 for q in questions if q.is_multiple_choice),
        "n_open": sum(1 for q in questions if not q.is_multiple_choice),
        "categories": dict(Counter(q.category for q in questions).most_common()),
        "labels": dict(Counter(q.label for q in questions if q.label).most_common()),
        "answer_letters": dict(sorted(letters.items())),
        "n_with_start_pose": sum(1 for q in questions if q.init_pose or q.habitat_start),
        "n_with_gt_path": sum(1 for q in questions if q.gt_path_length_m is not None),
        "n_scenes": len(scenes),
        "scenes": dict(scenes.most_common()),
    }


def benchmark_info(spec: str) -> dict[str, Any]:
    """Load ``spec`` and describe it: {spec, kind, n_questions, n_multiple_choice, n_open,
    categories {cat: n}, labels {raw label: n}, answer_letters {letter: n}, n_with_start_pose,
    n_with_gt_path (questions with a ground-truth path length), n_scenes, scenes {scene_id: n}}.
    With a path-length side file (``a-eqa:JSON,gt=PATHS_JSON``) also ``gt_paths`` {file,
    n_entries, n_used, n_ignored, n_questions_without, questions_without}: the entries used, those
    of questions outside the file (ignored), and the questions the side file has no entry for.
    Malformed input raises DataFormatError (file and line)."""
    kind, files = parse_spec(spec)
    questions = load_benchmark(spec)
    info: dict[str, Any] = {"spec": spec, "kind": kind, **questions_info(questions)}
    gt_file = split_named(files)[1].get("gt")
    if gt_file is not None:
        from fasteqa.bench.openeqa import gt_paths_usage

        info["gt_paths"] = gt_paths_usage(questions, gt_file)
    return info


def _percent_table(counts: dict[str, int], total: int, limit: int | None = None) -> list[str]:
    items = list(counts.items())
    shown = items if limit is None else items[:limit]
    width = max((len(str(k)) for k, _ in shown), default=0)
    lines = [f"  {str(k):<{width}}  {v:>6}  {100.0 * v / max(total, 1):5.1f} %" for k, v in shown]
    if len(items) > len(shown):
        lines.append(f"  ... and {len(items) - len(shown)} more")
    return lines


def format_info(info: dict[str, Any], max_scenes: int = 10) -> str:
    """The human-readable form of ``benchmark_info``."""
    n = info["n_questions"]
    out = [
        f"{info['spec']} ({info['kind']}): {n} questions, {info['n_multiple_choice']} multiple choice, "
        f"{info['n_open']} open, {info['n_with_start_pose']} with a start pose, "
        f"{info['n_with_gt_path']} with a ground-truth path length",
        "categories:",
        *_percent_table(info["categories"], n),
    ]
    gt = info.get("gt_paths")
    if gt:
        line = (
            f"path lengths from {gt['file']}: {gt['n_entries']} entries, {gt['n_used']} used, "
            f"{gt['n_ignored']} ignored (not in the questions file)"
        )
        if gt["n_questions_without"]:
            shown = ", ".join(gt["questions_without"][:5])
            more = " ..." if gt["n_questions_without"] > 5 else ""
            line += f"; {gt['n_questions_without']} question(s) without one: {shown}{more}"
        out.append(line)
    if info["labels"] and info["labels"] != info["categories"]:
        out += ["labels:", *_percent_table(info["labels"], n)]
    if info["answer_letters"]:
        out += ["answer letters:", *_percent_table(info["answer_letters"], info["n_multiple_choice"])]
    out += [f"scenes: {info['n_scenes']}", *_percent_table(info["scenes"], n, limit=max_scenes)]
    return "\n".join(out)
