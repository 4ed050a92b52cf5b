"""What goes wrong in the pose stage, as types a caller can branch on."""

from __future__ import annotations


class PoseError(ValueError):
    """A pose that cannot be estimated; the message says why."""


class PoseInputError(PoseError):
    """Bad input: an empty mask, a box off the image, NaN depth, too few points, a missing mesh file."""


class PoseLost(PoseError):
    """The registration found no pose that fits (its best fitness is below the threshold): lost, not wrong."""

    def __init__(self, name: str, fitness: float, threshold: float) -> None:
        self.name, self.fitness, self.threshold = name, fitness, threshold
        super().__init__(f"no pose of {name} fits the observed points: best fitness {fitness:.2f} is below "
                         f"{threshold:.2f}")
