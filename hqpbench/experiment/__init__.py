"""Experiments: the YAML schema, building tasks on the robot, the control loop, run folders."""

from .builder import Experiment, build_experiment
from .config import ExperimentConfig, load_experiment
from .runner import RunResult, run_experiment

__all__ = ["Experiment", "ExperimentConfig", "RunResult", "build_experiment", "load_experiment", "run_experiment"]
