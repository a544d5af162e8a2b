"""Graph stage: leaf adjacency (:mod:`~skyroute.graph.adjacency`), edge costs
(:mod:`~skyroute.graph.cost`) and risk-scaled A* (:mod:`~skyroute.graph.astar`)."""

from skyroute.graph.adjacency import Adjacency, adjacency
from skyroute.graph.astar import astar
from skyroute.graph.cost import CostModel, default_cost, edge_weights, heuristic_scale, resolve_cost

__all__ = [
    "Adjacency",
    "CostModel",
    "adjacency",
    "astar",
    "default_cost",
    "edge_weights",
    "heuristic_scale",
    "resolve_cost",
]
