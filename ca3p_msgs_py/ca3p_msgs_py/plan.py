"""Plan types: what a planner returns and the controller executes.

A :class:`Plan` is a sequence of :class:`PlanStep`, one per tree node on the solution path
(the start first). Units SI, poses ``(x, y, theta)`` in ``world``. Faces are edge indices of
the target's footprint (for a box: 0 = +x front, 1 = +y left, 2 = -x back, 3 = -y right);
``contact_offset`` is measured from the face's midpoint along the face's counter-clockwise
direction (for the -x face of a box that is body -y). Forces are normalised so that the body
twist is ``A J_c^T f`` with ``A = diag(1, 1, 1/c^2)``: they are in m/s.

A step's inputs (``f_n``, ``f_t``, ``slide_rate``, ``face``, ``contact_offset``, ``rod``) are those
applied *from* this step's pose to reach the next one; the last step holds zeros and the face
and contact it ended with. ``face_switch`` marks a step whose face differs from the previous
step's: the pusher repositions (without force) before applying that step's input.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

PLAN_FORMAT = "ca3p-plan/1"

#: JSON Schema (draft 2020-12) of a plan file, as written by :meth:`Plan.to_json`.
PLAN_JSON_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "ca3p-plan/1",
    "type": "object",
    "required": ["format", "scene", "planner", "steps"],
    "properties": {
        "format": {"const": PLAN_FORMAT},
        "scene": {"type": "string", "description": "scene name (file stem)"},
        "planner": {"type": "string", "enum": ["ca3p", "ca3p-s", "rrtc"]},
        "plan_id": {"type": "integer", "description": "nanoseconds; the header.stamp of the plan's messages"},
        "seed": {"type": ["integer", "null"]},
        "step_time": {"type": "number", "description": "nominal seconds per step (tau)"},
        "stats": {"type": "object",
                  "description": "planning_time_s, nodes, path_length_m, face_switches, obstacles_moved, ..."},
        "steps": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["t", "pose", "face", "contact_offset", "rod", "f_n", "f_t", "slide_rate", "obstacles"],
                "properties": {
                    "t": {"type": "number", "description": "nominal plan time, s"},
                    "pose": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
                    "face": {"type": "integer", "minimum": 0},
                    "contact_offset": {"type": "number", "description": "m along the face from its midpoint"},
                    "rod": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2,
                            "description": "rod axis position in world, m"},
                    "f_n": {"type": "number", "description": "normal force, normalised (m/s)"},
                    "f_t": {"type": "number", "description": "tangential force, normalised (m/s)"},
                    "slide_rate": {"type": "number", "description": "contact sliding velocity along the face, m/s"},
                    "face_switch": {"type": "boolean"},
                    "obstacles": {"type": "object", "additionalProperties": {
                        "type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}},
                },
            },
        },
    },
}


@dataclass
class PlanStep:
    """One plan step; see the module docstring for the conventions."""

    t: float
    pose: tuple[float, float, float]
    face: int
    contact_offset: float
    rod: tuple[float, float]
    f_n: float = 0.0
    f_t: float = 0.0
    slide_rate: float = 0.0
    obstacles: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    face_switch: bool = False

    def to_dict(self) -> dict:
        d = asdict(self)
        d["pose"], d["rod"] = list(self.pose), list(self.rod)
        d["obstacles"] = {k: list(v) for k, v in self.obstacles.items()}
        return d

    @staticmethod
    def from_dict(d: dict) -> PlanStep:
        return PlanStep(
            t=float(d["t"]), pose=tuple(float(v) for v in d["pose"]), face=int(d["face"]),
            contact_offset=float(d["contact_offset"]), rod=tuple(float(v) for v in d["rod"]),
            f_n=float(d["f_n"]), f_t=float(d["f_t"]), slide_rate=float(d["slide_rate"]),
            obstacles={k: tuple(float(x) for x in v) for k, v in d["obstacles"].items()},
            face_switch=bool(d.get("face_switch", False)),
        )


@dataclass
class Plan:
    """A planned retrieval: steps from the start to the goal, with the planner's statistics."""

    scene: str
    planner: str
    steps: list[PlanStep]
    step_time: float = 0.05
    plan_id: int = 0
    seed: int | None = None
    stats: dict = field(default_factory=dict)

    @property
    def obstacle_names(self) -> list[str]:
        return list(self.steps[0].obstacles) if self.steps else []

    @property
    def face_switches(self) -> int:
        return sum(1 for s in self.steps[1:] if s.face_switch)

    @property
    def path_length(self) -> float:
        """Length of the slider centre's path (m): straight segments between steps."""
        return sum(math.hypot(b.pose[0] - a.pose[0], b.pose[1] - a.pose[1]) for a, b in zip(self.steps, self.steps[1:]))

    def to_dict(self) -> dict:
        return {"format": PLAN_FORMAT, "scene": self.scene, "planner": self.planner, "plan_id": self.plan_id,
                "seed": self.seed, "step_time": self.step_time, "stats": self.stats,
                "steps": [s.to_dict() for s in self.steps]}

    def to_json(self, indent: int | None = 1) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @staticmethod
    def from_dict(d: dict) -> Plan:
        if d.get("format") != PLAN_FORMAT:
            raise ValueError(f"format: expected {PLAN_FORMAT!r}, got {d.get('format')!r}")
        return Plan(scene=d["scene"], planner=d["planner"], steps=[PlanStep.from_dict(s) for s in d["steps"]],
                    step_time=float(d.get("step_time", 0.05)), plan_id=int(d.get("plan_id", 0)),
                    seed=d.get("seed"), stats=dict(d.get("stats", {})))

    @staticmethod
    def from_json(text: str) -> Plan:
        return Plan.from_dict(json.loads(text))
