"""How far bodies may overlap in a plan: one definition for the planner's acceptance and the validator.

docs/step_model.md ("After the step") states these rules; the planner rejects a step that breaks them and the
independent validator reports a plan that does. Depths are the minimum penetration depth of two footprints
(separating-axis test) or of the rod disc (its radius from ``tabletop.yaml``) into a footprint, in m. Pure:
imports nothing.
"""

from __future__ import annotations

#: Any body (target or movable obstacle) into a fixed obstacle (m): touching is allowed, pushing into it is not.
#: 0.1 mm covers the round-off of contact detection, far below what a camera or the arm can resolve.
FIXED_OVERLAP = 1e-4
#: The rod disc into any obstacle, fixed or movable (m): the rod only ever pushes the target.
ROD_OVERLAP = 1e-4
#: Two bodies that may both move (target and movable obstacle, two movable obstacles) into each other (m):
#: a pushed chain's explicit step lets a box turn a little into its neighbour; 0.3 mm keeps that out of sight.
BODY_OVERLAP = 3e-4


def pair_overlap(a_fixed: bool, b_fixed: bool) -> float:
    """The overlap (m) allowed between two bodies, by whether each is fixed (two fixed bodies never move)."""
    return FIXED_OVERLAP if a_fixed or b_fixed else BODY_OVERLAP

#: How far a plan's *start* may have the target inside a fixed obstacle (m, minimum translation): the planner
#: plans from the nearest non-penetrating pose instead (the target touching the block, the face against it
#: unusable for the rod), and the validator accepts a plan that starts there. 5 mm covers perception's noise on a
#: target really pressed against a block (a few mm seen in closed loop); a deeper overlap is an invalid start.
START_OVERLAP = 0.005
