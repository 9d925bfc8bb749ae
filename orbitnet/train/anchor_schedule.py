"""How the anchor term's weight changes over a run (``TrainConfig.anchor_schedule``).

The anchor (:class:`orbitnet.losses.AnchorLoss`, not in the paper) fixes the phase of the latent
orbit and gives the encoder a pose signal from the first step; once the phase is fixed, the
paper's relative constraints and orbit reconstruction can do the work alone. A schedule holds the
weight ``--anchor-weight`` until a step and then takes it to 0:

* ``constant`` (default): the weight throughout, as every run before schedules existed.
* ``linear:START:END``: the full weight before step ``START``, falling linearly to 0 at ``END``,
  0 from then on.
* ``cosine:START:END``: the same with a half cosine (slow at both ends).
* ``until:STEP``: the full weight before ``STEP``, 0 from it on (the anchor dropped).

Steps are 0-based iteration indices, as in :meth:`orbitnet.train.TrainConfig.stage_at`: the
step that makes checkpoint ``step_0000100.pt`` is step 99. Torch-free (the command line builds
its options from the config without torch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["AnchorSchedule", "SCHEDULE_FORMS"]

#: The forms of a schedule, for messages and help.
SCHEDULE_FORMS = "constant, linear:START:END, cosine:START:END or until:STEP"


@dataclass(frozen=True)
class AnchorSchedule:
    """A factor in [0, 1] on the anchor weight for each step (see the module's docstring).

    Attributes
    ----------
    shape : {"constant", "linear", "cosine"}
    start, end : int
        The steps where the factor leaves 1 and reaches 0 (``start <= end``; equal: a drop).
    """

    shape: str = "constant"
    start: int = 0
    end: int = 0

    @classmethod
    def parse(cls, spec: str) -> "AnchorSchedule":
        """The schedule of ``spec``; ``ValueError`` naming ``anchor_schedule`` and the forms."""
        if not isinstance(spec, str):
            raise ValueError(f"anchor_schedule must be a string ({SCHEDULE_FORMS}), got {spec!r:.80}")
        name, *steps = [part.strip() for part in spec.strip().split(":")]
        arity = {"constant": 0, "linear": 2, "cosine": 2, "until": 1}
        if name not in arity or len(steps) != arity[name] or not all(s.isdigit() for s in steps):
            raise ValueError(f"anchor_schedule must be {SCHEDULE_FORMS} (steps as integers >= 0), got {spec!r}")
        if name == "constant":
            return cls()
        if name == "until":
            return cls("linear", int(steps[0]), int(steps[0]))
        start, end = int(steps[0]), int(steps[1])
        if end < start:
            raise ValueError(f"anchor_schedule {spec!r}: END must be at least START, got {end} < {start}")
        return cls(name, start, end)

    def factor(self, step: int) -> float:
        """The factor on the anchor weight at ``step`` (a 0-based iteration index)."""
        if self.shape == "constant" or step < self.start:
            return 1.0
        if step >= self.end:
            return 0.0
        t = (step - self.start) / (self.end - self.start)  # in [0, 1)
        return 1.0 - t if self.shape == "linear" else 0.5 * (1.0 + math.cos(math.pi * t))
