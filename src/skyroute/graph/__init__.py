"""Graph stage: leaf adjacency (:mod:`~skyroute.graph.adjacency`), edge costs
(:mod:`~skyroute.graph.cost`), risk-scaled A* (:mod:`~skyroute.graph.astar`) and its
optional landmark (ALT) bounds (:mod:`~skyroute.graph.landmarks`)."""

from skyroute.graph.adjacency import Adjacency, adjacency
from skyroute.graph.astar import astar
from skyroute.graph.cost import (
    DEFAULT_RISK_WEIGHT,
    CostModel,
    default_cost,
    edge_weights,
    heuristic_scale,
    objective_edge_weights,
    objective_scale,
    resolve_cost,
)
from skyroute.graph.landmarks import Landmarks, load_landmarks, save_landmarks

__all__ = [
    "DEFAULT_RISK_WEIGHT",
    "Adjacency",
    "CostModel",
    "Landmarks",
    "adjacency",
    "astar",
    "default_cost",
    "edge_weights",
    "heuristic_scale",
    "load_landmarks",
    "objective_edge_weights",
    "objective_scale",
    "resolve_cost",
    "save_landmarks",
]
