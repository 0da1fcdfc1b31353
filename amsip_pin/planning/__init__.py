"""Planning, the paper's Section III: the population evaluator of AMSIP (`evaluator`), the
1-step GA (`ga`) and the preview planner that runs it over the preview points (`preview`);
and motion planning between two configurations, OMPL on the whole-body model (`motion`,
with its validity check `validity` and its timing `timing`)."""

from .evaluator import Evaluation, PopulationEvaluator
from .ga import GAOptions, GAResult, OneStepGA
from .motion import PLANNERS, HandPath, PlannedPath, plan
from .preview import PreviewPlanner

__all__ = [
    "PLANNERS",
    "Evaluation",
    "GAOptions",
    "GAResult",
    "HandPath",
    "OneStepGA",
    "PlannedPath",
    "PopulationEvaluator",
    "PreviewPlanner",
    "plan",
]
