"""The thesis's experiments, PbIRL against IOC with simulated experts, and the report they make."""

from backend.evaluation.experiment import (
    CONTEXTS,
    THESIS_REFERENCE,
    EvaluationConfig,
    Mission,
    run_evaluation,
    run_mission,
    sample_missions,
    train_ioc,
    train_pbirl,
    true_weights,
)
from backend.evaluation.report import summarise, write_report

__all__ = [
    "CONTEXTS",
    "THESIS_REFERENCE",
    "EvaluationConfig",
    "Mission",
    "run_evaluation",
    "run_mission",
    "sample_missions",
    "summarise",
    "train_ioc",
    "train_pbirl",
    "true_weights",
    "write_report",
]
