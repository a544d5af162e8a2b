"""Graph stage: leaf adjacency (:mod:`~skyroute.graph.adjacency`), the search graph
(:mod:`~skyroute.graph.leaf_graph`), edge costs (:mod:`~skyroute.graph.cost`), risk-scaled A*
``astar(graph, source, target, cost=)`` (:mod:`~skyroute.graph.astar`) and its optional landmark
(ALT) bounds (:mod:`~skyroute.graph.landmarks`)."""

from skyroute.graph.adjacency import Adjacency, adjacency
from skyroute.graph.astar import astar
from skyroute.graph.cost import (
    DEFAULT_RISK_WEIGHT,
    CostModel,
    EdgeCost,
    default_cost,
    edge_weights,
    heuristic_scale,
    objective_edge_weights,
    objective_scale,
    resolve_cost,
)
from skyroute.graph.landmarks import Landmarks, load_landmarks, save_landmarks
from skyroute.graph.leaf_graph import LeafGraph

__all__ = [
    "DEFAULT_RISK_WEIGHT",
    "Adjacency",
    "CostModel",
    "EdgeCost",
    "Landmarks",
    "LeafGraph",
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
