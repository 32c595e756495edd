"""Helpers shared by the agent tests."""

from fasteqa.types import Pose, Question

SMALL_CAMERA = {"camera.width": 160, "camera.height": 120}


def question_about(sim, category: str = "sofa", qid: str = "q0") -> Question:
    """A multiple-choice location question about the first object of ``category`` in the house."""
    meta = sim.metadata
    obj = next(o for o in meta.objects if o.category == category)
    room = meta.room(obj.room_id)
    others = [r.name for r in meta.rooms if r.name != room.name][:3]
    choices = tuple([room.name, *others])
    start = next(r for r in meta.rooms if r.id != room.id)
    x, y = start.center
    init = Pose(x, y, 0.0) if sim.is_navigable(x, y) else None
    return Question(
        question_id=qid,
        scene_id=sim.scene_id,
        question=f"Where is the {category}?",
        choices=choices,
        answer="A",
        category="location",
        evidence=(obj.id,),
        init_pose=init,
    )
