"""Planning, the paper's Section III: the population evaluator of AMSIP (`evaluator`), the
1-step GA (`ga`) and the preview planner that runs it over the preview points (`preview`)."""

from .evaluator import Evaluation, PopulationEvaluator
from .ga import GAOptions, GAResult, OneStepGA
from .preview import PreviewPlanner

__all__ = [
    "Evaluation",
    "GAOptions",
    "GAResult",
    "OneStepGA",
    "PopulationEvaluator",
    "PreviewPlanner",
]
