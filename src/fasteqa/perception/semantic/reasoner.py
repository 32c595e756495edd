"""The semantic backend's stop decider and answerer: reasoning over what the memory views show.

Only objects visible in the memory observations (and, for the stop decision, the current view)
with at least ``min_object_fraction`` of a view count; their attributes (category as perceived,
colour, state, room, size) come from the scene's object table. Objects never seen do not exist for
the reasoner, so success measures exploration and memory.

Multiple choice: every choice is scored against the evidence by question type and the best wins
(ties: the earlier choice); when the choices offer objects to look at ("Which lamp is on?"), each
is scored by what the memory shows of it (``options``). Without usable evidence the
answer is the least-committal choice (a "no"/"none"/"nothing" choice if there is one, else the
first real choice), deterministically.
Open questions get a short phrase. The reasoning text lists the views checked and what was seen.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from fasteqa.perception import vocabulary as V
from fasteqa.perception.config import SemanticConfig
from fasteqa.perception.lexical.lexicon import is_placeholder_choice, numbers_in, states_in, tokenize, yes_no
from fasteqa.perception.semantic.options import answer_options
from fasteqa.perception.semantic.scene import Evidence, SceneBinding, SceneState, Sighting, Verdict
from fasteqa.records import AnswerResult, MemoryItem, StopDecision
from fasteqa.types import EpisodeTask, Observation, ParsedQuestion, RoomInfo, Target, choice_letter

_NEAR = re.compile(r"\b(next to|near|beside|by|close to|around|on|under|above|below|behind|in front of|at)\b")
# Things that lie under or around everything: never the answer to "what is next to X".
_FLAT = frozenset({"rug", "wall", "floor", "ceiling", "door", "window"})
_NONCOMMITTAL = ("none", "nothing", "neither", "unknown", "not sure", "no")


class SemanticReasoner:
    """``Reasoner`` over memory views of the scene ``binding`` is bound to."""

    def __init__(self, config: SemanticConfig, binding: SceneBinding):
        self.config = config
        self.parser = binding.parser
        self._binding = binding

    @property
    def scene(self) -> SceneState:
        return self._binding.scene

    # ------------------------------------------------------------------------- protocol
    def should_stop(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        current: Observation | None = None,
    ) -> StopDecision:
        observations = [m.observation for m in memory] + ([current] if current is not None else [])
        ev, verdict = self._reason(question, parsed, observations)
        text = self._reasoning(ev, parsed, verdict)
        return StopDecision(verdict.confident, text, 1.0 if verdict.confident else 0.0)

    def answer(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        chain_of_thought: bool = True,
    ) -> AnswerResult:
        ev, verdict = self._reason(question, parsed, [m.observation for m in memory])
        if question.choices:
            index = self._pick(question.choices, verdict.scores)
            answer = choice_letter(index)
            final = f"{answer}) {question.choices[index]}"
        else:
            answer = final = verdict.phrase or "unknown"
        reasoning = self._reasoning(ev, parsed, verdict) if chain_of_thought else ""
        raw = f"{reasoning}\nAnswer: {final}".strip()
        return AnswerResult(answer=answer, reasoning=reasoning, raw=raw)

    # ------------------------------------------------------------------------- reasoning
    def _reason(self, question: EpisodeTask, parsed: ParsedQuestion, observations: Sequence[Observation]):
        scene = self.scene
        cfg = self.config
        ev = Evidence(scene, observations, cfg.min_object_fraction, cfg.min_room_fraction)
        real = [(i, c) for i, c in enumerate(question.choices or ()) if not is_placeholder_choice(c)]
        offered = self.parser.option_targets(question.question, question.choices)
        options = {i: t for i, t in enumerate(offered) if t is not None}
        if options:  # "Which lamp is on?": each offered object is looked at
            lex = self.parser.lexicon
            return ev, answer_options(lex, ev, parsed, question.question, real, options)
        qtype = self._effective_type(parsed.question_type, real)
        handler = getattr(self, f"_{qtype}", self._other)
        verdict = handler(ev, parsed, question.question, real) if parsed.targets else Verdict()
        if qtype in ("count", "existence") and parsed.targets:
            self._check_views(ev, parsed.targets[0], qtype, verdict)
        return ev, verdict

    def _check_views(self, ev: Evidence, target: Target, qtype: str, verdict: Verdict) -> None:
        """Count and existence questions stop only after several distinct views were checked: of
        the target's room when it has one (then "not there" is an answer too); a house-wide count
        never stops early (any unexplored room may hold more)."""
        need = self.config.min_distinct_views
        checked = ev.views_of_room(target.room) if target.room else len(ev.views)
        if qtype == "count":  # a room checked from several views: what was seen is the count, 0 too
            verdict.confident = target.room is not None and checked >= need
        elif target.room is not None and checked >= need:
            verdict.confident = True  # the room was checked from several views: seen or not
        else:
            verdict.confident = verdict.confident and checked >= need
        if checked < need:
            where = f"of the {target.room}" if target.room else ""
            verdict.notes.append(
                f"only {checked} distinct views {where} checked, need {need}".replace("  ", " ")
            )
        elif qtype == "count" and target.room is None:
            verdict.notes.append("a house-wide count: keep exploring")

    def _effective_type(self, qtype: str, real: list[tuple[int, str]]) -> str:
        """The parsed type, corrected by the form of the choices (all colours, all numbers)."""
        if not real or qtype == "comparison":
            return qtype
        lex = self.parser.lexicon
        if all(lex.colors(c) and not lex.canonical_object(c) for _, c in real):
            return "attribute"
        if qtype in ("other", "identification", "existence") and all(numbers_in(c) for _, c in real):
            return "count"
        return qtype

    @staticmethod
    def _pick(choices: Sequence[str], scores: dict[int, float] | None) -> int:
        if scores:
            best = max(scores.values())
            if best > 0:
                return min(i for i, s in scores.items() if s == best)
        real = [(i, c) for i, c in enumerate(choices) if not is_placeholder_choice(c)] or list(
            enumerate(choices)
        )
        for i, c in real:
            words = " ".join(tokenize(c))
            if any(re.search(rf"\b{w}\b", words) for w in _NONCOMMITTAL) and yes_no(c) is not True:
                return i
        return real[0][0]

    def _reasoning(self, ev: Evidence, parsed: ParsedQuestion, verdict: Verdict) -> str:
        relevant: list[Sighting] = []
        lex = self.parser.lexicon
        for t in parsed.targets:
            if lex.canonical_object(t.name) is None and lex.room_type(t.name) is not None:  # a room
                found = [s for s in ev.sightings.values() if ev.scene.room_matches(t.name, s.info.room_id)]
            else:
                found = ev.of(t)
            relevant += [s for s in found if s not in relevant]
        others = [s for s in ev.sightings.values() if s not in relevant]
        shown = relevant[:8] + sorted(others, key=lambda s: -s.best_fraction)[: max(0, 8 - len(relevant))]
        lines = [f"Checked {len(ev.views)} distinct views; {len(ev.sightings)} objects seen."]
        for s in shown:
            o = s.info
            where = f"in the {s.room.name}" if s.room else "outside any room"
            attrs = ", ".join(a for a in (o.color, o.state) if a)
            lines.append(
                f"- {s.category} #{o.id} {where} ({'x'.join(f'{v:.1f}' for v in o.size_m)} m"
                f"{', ' + attrs if attrs else ''}; {len(s.views)} view(s))"
            )
        wanted = ", ".join(t.text for t in parsed.targets) or "nothing"
        if not relevant:
            lines.append(f"No {wanted} seen.")
        lines += verdict.notes
        return "\n".join(lines)

    # ------------------------------------------------------------------------- scoring helpers
    def _room_score(self, choice: str, room: RoomInfo | None) -> float:
        """2 when the choice names the room, 1 when it names its type, else 0."""
        if room is None:
            return 0.0
        words = " ".join(tokenize(choice))
        name = " ".join(tokenize(room.name))
        mentioned = [m for m in self.parser.lexicon.mentions(words.split()) if m.kind == "room"]
        if any(m.phrase == name for m in mentioned):  # "guest bathroom" is not "bathroom"
            return 2.0
        if not mentioned and re.search(rf"\b{re.escape(name)}\b", words):  # outside the vocabulary
            return 2.0
        return 1.0 if any(self.scene.room_matches(m.phrase, room.id) for m in mentioned) else 0.0

    def _names_category(self, choice: str, sighting: Sighting) -> bool:
        lex = self.parser.lexicon
        name = lex.object_mention(choice)
        return name is not None and lex.category_matches(name.singular, sighting.category)

    @staticmethod
    def _polarity_scores(real: list[tuple[int, str]], truth: bool) -> dict[int, float] | None:
        scores = {i: 1.0 for i, c in real if yes_no(c) is truth}
        return scores or None

    # ------------------------------------------------------------------------- question types
    def _location(self, ev: Evidence, parsed: ParsedQuestion, text: str, real) -> Verdict:
        seen = ev.of(parsed.targets[0])
        if not seen:
            return Verdict()
        weight: dict[int, float] = {}
        for s in seen:
            weight[s.info.room_id] = weight.get(s.info.room_id, 0.0) + s.best_fraction
        room = self.scene.rooms.get(max(weight, key=lambda r: (weight[r], -r)))
        near = ev.near(seen[:1], self.config.near_distance_m)
        scores = {}
        for i, c in real:
            bonus = 0.5 if any(self._names_category(c, s) for s in near) else 0.0
            scores[i] = self._room_score(c, room) + bonus
        phrase = f"in the {room.name}" if room else "outside"
        return Verdict(scores, phrase, True, [f"The {parsed.targets[0].name} is {phrase}."])

    def _existence(self, ev: Evidence, parsed: ParsedQuestion, text: str, real) -> Verdict:
        seen = ev.of(parsed.targets[0])
        truth = bool(seen)
        scores = self._polarity_scores(real, truth)
        if scores is None and real:
            return self._other(ev, parsed, text, real)
        if truth and scores:  # "Yes, in the bathroom" / "Yes, in the guest bathroom": where it was seen
            scores = {i: 1.0 + self._room_score(c, seen[0].room) for i, c in real if i in scores}
        note = f"A {parsed.targets[0].text} was {'seen' if truth else 'not seen'}."
        return Verdict(scores, "yes" if truth else "no", truth, [note])

    def _state(self, ev: Evidence, parsed: ParsedQuestion, text: str, real) -> Verdict:
        seen = [s for s in ev.of(parsed.targets[0]) if s.info.state]
        if not seen:
            return Verdict()
        state = V.STATE_SYNONYMS.get(seen[0].info.state.lower(), seen[0].info.state.lower())
        asked = set(states_in(text))
        asked_state = asked.pop() if len(asked) == 1 else None  # "is it on?" vs "on or off?"
        scores = {}
        for i, c in real:
            polarity = yes_no(c)
            if polarity is not None and asked_state is not None:
                scores[i] = 1.0 if polarity == (state == asked_state) else 0.0
            else:
                scores[i] = 1.0 if state in states_in(c) else 0.0
        return Verdict(scores, state, True, [f"The {parsed.targets[0].text} is {state}."])

    def _attribute(self, ev: Evidence, parsed: ParsedQuestion, text: str, real) -> Verdict:
        lex = self.parser.lexicon
        target = parsed.targets[0]
        color = None
        if lex.canonical_object(target.name) in ("floor", "wall") and target.room:
            for rid in ev.rooms_seen:
                if self.scene.room_matches(target.room, rid):
                    room = self.scene.rooms[rid]
                    color = (
                        room.floor_color if lex.canonical_object(target.name) == "floor" else room.wall_color
                    )
                    break
        else:
            seen = [s for s in ev.of(target) if s.info.color]
            color = seen[0].info.color if seen else None
        if color is None:
            return Verdict()
        exact = " ".join(tokenize(color))
        color = (lex.colors(color) or [exact])[0]  # "pale green" -> green
        scores = {
            i: 2.0 if " ".join(tokenize(c)) == exact else float(color in lex.colors(c)) for i, c in real
        }
        return Verdict(scores, exact, True, [f"The {target.text} is {exact}."])

    def _count(self, ev: Evidence, parsed: ParsedQuestion, text: str, real) -> Verdict:
        n = len(ev.of(parsed.targets[0]))
        scores = {}
        for i, c in real:
            values = numbers_in(c) or ([0] if yes_no(c) is False else [])
            if values:
                scores[i] = 1.0 / (1.0 + abs(values[0] - n))
        note = f"{n} distinct {parsed.targets[0].text} seen."
        return Verdict(scores or None, str(n), n > 0, [note])

    def _identification(self, ev: Evidence, parsed: ParsedQuestion, text: str, real) -> Verdict:
        lex = self.parser.lexicon
        scene = self.scene
        objects = [t for t in parsed.targets if lex.canonical_object(t.name)]
        rooms = [t.name for t in parsed.targets if not lex.canonical_object(t.name) and lex.room_type(t.name)]
        candidates: list[Sighting] = []
        closeness: dict[int, float] = {}  # object id -> weight of the candidate
        rooms_mode = False
        if objects and (_NEAR.search(" ".join(tokenize(text))) or not rooms):
            anchors = [s for t in objects for s in ev.of(t)]
            near = ev.near(anchors, self.config.near_distance_m) if anchors else []
            for s in near:  # the nearest object in the same room answers "what is next to X"
                if (
                    any(scene.matches(t.name, s.info.id) for t in objects)
                    or lex.canonical_object(s.category) in _FLAT
                ):
                    continue
                same_room = [a for a in anchors if a.info.room_id == s.info.room_id]
                if not same_room:
                    continue
                d = min(math.dist(s.info.position[:2], a.info.position[:2]) for a in same_room)
                candidates.append(s)
                closeness[s.info.id] = 1.0 / (1.0 + d)
        elif rooms:
            rooms_mode = True
            colors = set(lex.colors(text))  # "What is the red object in the den?"
            for s in ev.sightings.values():
                if colors and not (s.info.color and colors & set(lex.colors(s.info.color))):
                    continue
                if any(scene.room_matches(r, s.info.room_id) for r in rooms):
                    candidates.append(s)
                    closeness[s.info.id] = min(s.best_fraction * 10.0, 1.0)
        if not candidates:
            return Verdict()
        candidates.sort(key=lambda s: (-closeness[s.info.id], s.info.id))
        scores = {}
        for i, c in real:
            hits = [closeness[s.info.id] for s in candidates if self._names_category(c, s)]
            scores[i] = 1.0 + max(hits) if hits else 0.0
        shown = candidates[:1] if closeness and not rooms_mode else candidates[:2]
        phrase = " and ".join(dict.fromkeys(s.category for s in shown))
        confident = (max(scores.values()) > 0) if scores else True
        return Verdict(scores or None, phrase, confident, [f"Seen there: {phrase}."])

    def _comparison(self, ev: Evidence, parsed: ParsedQuestion, text: str, real) -> Verdict:
        if len(parsed.targets) < 2:
            return self._other(ev, parsed, text, real)
        ta, tb = parsed.targets[:2]
        sa, sb = ev.of(ta), ev.of(tb)
        if ta == tb or not sa or not sb:
            return Verdict()
        a, b = sa[0].info, sb[0].info
        words = " ".join(tokenize(text))
        if re.search(r"\b(same|different) colou?rs?\b", words):
            if not (a.color and b.color):
                return Verdict()
            ca, cb = (" ".join(tokenize(o.color or "?")) for o in (a, b))  # the exact colour names
            truth = ca == cb if "same" in words else ca != cb
            winner = None
        else:
            measure = _measure(words)
            larger = measure(a) > measure(b)
            smaller = re.search(r"\b(smaller|shorter|narrower|lower|lighter)\b", words) is not None
            truth = (not larger) if smaller else larger
            winner = sa[0] if truth else sb[0]
        scores = self._polarity_scores(real, truth)
        phrase = "yes" if truth else "no"
        if scores is None and winner is not None:
            scores = {
                i: self._room_score(c, winner.room) + (1.0 if self._names_category(c, winner) else 0.0)
                for i, c in real
            }
            phrase = f"the {winner.category} in the {winner.room.name}" if winner.room else winner.category
        return Verdict(scores, phrase, True, [f"Compared {ta.text} and {tb.text}: {phrase}."])

    def _other(self, ev: Evidence, parsed: ParsedQuestion, text: str, real) -> Verdict:
        seen = [s for t in parsed.targets for s in ev.of(t)]
        if not seen:
            return Verdict()
        near = ev.near(seen[:1], self.config.near_distance_m)
        scores = {}
        for i, c in real:
            scores[i] = self._room_score(c, seen[0].room) + sum(
                0.5 for s in near[:5] if self._names_category(c, s)
            )
        phrase = f"the {seen[0].category} in the {seen[0].room.name}" if seen[0].room else seen[0].category
        return Verdict(scores or None, phrase, True, [f"Seen: {phrase}."])


def _measure(words: str):
    """The size measure a comparative asks about: height, horizontal length or volume."""
    if re.search(r"\b(taller|shorter|higher|lower)\b", words):
        return lambda o: o.size_m[2]
    if re.search(r"\b(longer|wider|narrower)\b", words):
        return lambda o: max(o.size_m[0], o.size_m[1])
    return lambda o: o.size_m[0] * o.size_m[1] * o.size_m[2]
