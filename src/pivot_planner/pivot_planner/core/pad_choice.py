# Copyright 2026 pivot_feeder_ws maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Which fingertip pads of the gripper's set feed a part type best (a tool change per type).

By the planner's prediction: a dropped part is fed when the target pose is reachable from the
stable pose it lands on within the plan length, so a pad set's score is the drop-probability
mass of those start poses. Ties go to the pads that feed most of that mass seated
(GripperModel.with_seated_pads: every contact half the pad's size from its face's concave
edges; 12 mm pads gripping a T-profile's stem 2.1 mm below its flange bore on the flange, and
11 of 12 parts were recirculated, where 4 mm pads fed 10 of 12), then to those with fewer
expected
grasps (over the parts it feeds), then to the larger pads (a larger face seats more firmly).
A part definition that names its pads (``pads: 9mm``) gets those.
"""

from dataclasses import dataclass, replace
from typing import Callable, Optional, Sequence, Tuple

import numpy as np

from .gripper import GripperModel
from .transition_graph import UNREACHABLE

__all__ = ['PadScore', 'PadChoice', 'score_pads', 'choose_pads', 'seat_scoring', 'TIE']

TIE = 1e-9   # scores closer than this are equal (they are sums of the same probabilities)


@dataclass(frozen=True)
class PadScore:
    """One pad set's prediction for a part type."""

    pad: str
    fed_probability: float    # drop-probability mass of the start poses that reach the target
    expected_grasps: float    # mean plan length over those start poses (nan: none)
    # the mass that reaches it with the pads seated on every face (nan: not scored, the pads
    # were not tied for the best fed_probability)
    seated_probability: float = float('nan')


@dataclass(frozen=True)
class PadChoice:
    """The pads mounted for a part type, and why."""

    pad: str
    named_by: Optional[str]           # who named them ('part definition', ...); None: picked
    scores: Tuple[PadScore, ...]      # every pad of the set, in the set's order; () if named

    def describe(self) -> str:
        """
        Describe the choice in one line for logs and reports.

        E.g. 'pads 9mm (picked: 100.0 % of drops fed, 1.03 grasps; 6mm 100.0 %, 1.03; 12mm 100.0 %,
        1.17)'.
        """
        if self.named_by is not None:
            return f'pads {self.pad} (named by the {self.named_by})'

        def seated(score):
            if np.isnan(score.seated_probability):
                return ''
            return f', {100.0 * score.seated_probability:.1f} % seated'

        def text(score):
            return (f'{100.0 * score.fed_probability:.1f} %, {score.expected_grasps:.2f}'
                    f'{seated(score)}')
        chosen = next(s for s in self.scores if s.pad == self.pad)
        others = '; '.join(f'{s.pad} {text(s)}' for s in self.scores if s.pad != self.pad)
        return (f'pads {self.pad} (picked: {100.0 * chosen.fed_probability:.1f} % of drops '
                f'fed{seated(chosen)}, {chosen.expected_grasps:.2f} grasps expected'
                f'{"; " + others if others else ""})')


def score_pads(pad: str, probabilities: Sequence[float], lengths: Sequence[int],
               max_steps: int) -> PadScore:
    """
    Return the score of ``pad``.

    From the drop probabilities of the m stable poses and the fewest grasps ``lengths`` (m,) from
    each to the target (UNREACHABLE: none).
    """
    p = np.asarray(probabilities, dtype=np.float64)
    lengths = np.asarray(lengths)
    fed = (lengths != UNREACHABLE) & (lengths <= max_steps)
    mass = float(p[fed].sum())
    expected = float((p[fed] * lengths[fed]).sum() / mass) if mass > 0.0 else float('nan')
    return PadScore(pad, mass, expected)


def seat_scoring(part) -> bool:
    """Return whether the pads for ``part`` get a seated score (its concave edges are few)."""
    from .grasp_plane import MAX_CONCAVE_EDGES, concave_edge_count
    return concave_edge_count(part) <= MAX_CONCAVE_EDGES


def choose_pads(gripper: GripperModel, probabilities: Sequence[float],
                lengths_for: Optional[Callable[[GripperModel], Sequence[int]]], max_steps: int,
                named: Optional[str] = None, named_by: str = 'part definition',
                score_seated: bool = True) -> PadChoice:
    """
    Return the pads of ``gripper``'s set to mount for a part.

    ``named`` if given (it must be one of the set), else the best by score_pads;
    ``lengths_for(gripper with those pads)`` gives the fewest grasps from each stable pose to
    the target. The pads tied for the best fed_probability are scored again seated
    (``lengths_for(gripper with those pads, seated)``), so that the others cost nothing more;
    not with ``score_seated`` False (a part with more concave edges than
    grasp_plane.MAX_CONCAVE_EDGES: see seat_scoring).
    """
    if named is not None:
        gripper.pad(named)
        return PadChoice(named, named_by, ())
    scores = [score_pads(pad.name, probabilities, lengths_for(gripper.with_pads(pad.name)),
                         max_steps) for pad in gripper.pads]
    most = max(score.fed_probability for score in scores)
    tied = [k for k, score in enumerate(scores) if most - score.fed_probability <= TIE]
    if score_seated and most > 0.0 and len(tied) > 1:
        for k in tied:
            seated = lengths_for(gripper.with_pads(scores[k].pad).with_seated_pads())
            scores[k] = replace(scores[k], seated_probability=score_pads(
                scores[k].pad, probabilities, seated, max_steps).fed_probability)
    sizes = {pad.name: pad.size for pad in gripper.pads}

    def better(a, b):
        if abs(a.fed_probability - b.fed_probability) > TIE:
            return a.fed_probability > b.fed_probability
        if abs(a.seated_probability - b.seated_probability) > TIE:   # False if either is nan
            return a.seated_probability > b.seated_probability
        if a.fed_probability > 0.0 and abs(a.expected_grasps - b.expected_grasps) > TIE:
            return a.expected_grasps < b.expected_grasps
        return sizes[a.pad] > sizes[b.pad]

    best = scores[0]
    for score in scores[1:]:
        if better(score, best):
            best = score
    return PadChoice(best.pad, None, tuple(scores))
