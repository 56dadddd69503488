"""Priority and parameter optimization (thesis chapter 5).

Costs and fitness of rollout traces (5.4–5.6, 5.12–5.16), priority functions of
normalized Gaussian RBFs (5.10, 5.11), a GA over WBC parameters (5.7), CMA-ES
over priority functions, kinematic and MuJoCo rollouts, and execution backends
(local processes, Ray).
"""

from .backends import LocalBackend, RayBackend, SerialBackend, make_backend
from .base import Backend, GenerationRecord, OptimizationResult, Problem
from .cmaes import CMAES
from .costs import GoalError, KineticEnergy, MaxJerk, TrackingError, WeightedSum, f1, f2, f3, f4
from .fitness import GAFitness, position_measures, regularizer
from .ga import GeneticAlgorithm
from .priority import PriorityEncoding, RBFPriority, rbf_features
from .problems import FunctionProblem
from .trace import RolloutTrace

__all__ = [
    "CMAES",
    "Backend",
    "FunctionProblem",
    "GAFitness",
    "GenerationRecord",
    "GeneticAlgorithm",
    "GoalError",
    "KineticEnergy",
    "LocalBackend",
    "MaxJerk",
    "OptimizationResult",
    "PriorityEncoding",
    "Problem",
    "RBFPriority",
    "RayBackend",
    "RolloutTrace",
    "SerialBackend",
    "TrackingError",
    "WeightedSum",
    "f1",
    "f2",
    "f3",
    "f4",
    "make_backend",
    "position_measures",
    "rbf_features",
    "regularizer",
]
