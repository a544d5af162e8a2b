"""Graph stage: leaf adjacency (:mod:`~skyroute.graph.adjacency`), edge costs
(:mod:`~skyroute.graph.cost`) and risk-scaled A* (:mod:`~skyroute.graph.astar`)."""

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

__all__ = [
    "DEFAULT_RISK_WEIGHT",
    "Adjacency",
    "CostModel",
    "adjacency",
    "astar",
    "default_cost",
    "edge_weights",
    "heuristic_scale",
    "objective_edge_weights",
    "objective_scale",
    "resolve_cost",
]
