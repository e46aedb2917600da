"""Networks on disk: one JSON file with the nodes, segments, fibre ids and
how the network was built."""

from __future__ import annotations

import json

import numpy as np

from fibrousx import validation
from fibrousx.network.graph import Network
from fibrousx.network.sizing import NetworkError
from fibrousx.results import read_document, write_json


def save(net: Network, path):
    write_json(path, {"kind": "fibrousx network", "width": net.width, "height": net.height,
                      "nodes": net.nodes, "edges": net.edges, "fibre": net.fibre, "info": net.info})


def load(path) -> Network:
    data = read_document(path, json.loads, NetworkError)
    if not isinstance(data, dict) or data.get("kind") != "fibrousx network":
        raise NetworkError(f"{path}: not a network file (write one with `fibrousx network generate`)")
    try:
        nodes = np.array(data["nodes"], dtype=float).reshape(-1, 2)
        edges = _indices(data["edges"]).reshape(-1, 2)
        fibre = _indices(data["fibre"]).reshape(-1)
        width, height = (validation.check(f"{path}:", k, data[k], lo=0, lo_open=True, error=NetworkError)
                         for k in ("width", "height"))
    except KeyError as exc:
        raise NetworkError(f"{path}: missing {exc}") from None
    except (TypeError, ValueError) as exc:
        if isinstance(exc, NetworkError):
            raise
        raise NetworkError(f"{path}: malformed network ({exc})") from None
    info = validation.table(f"{path}: info", data.get("info", {}), NetworkError)
    if "thickness" in info:
        validation.check(f"{path}: info", "thickness", info["thickness"], lo=0, lo_open=True, error=NetworkError)
    if not np.all(np.isfinite(nodes)):
        raise NetworkError(f"{path}: node coordinates must be finite numbers")
    if len(edges) == 0:
        raise NetworkError(f"{path}: the network has no fibre segments")
    if len(edges) and (edges.min() < 0 or edges.max() >= len(nodes)):
        raise NetworkError(f"{path}: a segment refers to a node that does not exist")
    if len(fibre) != len(edges):
        raise NetworkError(f"{path}: {len(fibre)} fibre ids for {len(edges)} segments")
    return Network(nodes, edges, fibre, width, height, info)


def _indices(values) -> np.ndarray:
    """Integers given as integers (a float index such as 0.5 is refused, not truncated)."""
    array = np.array(values)
    if array.size and not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"indices must be integers, got {array.dtype} values")
    return array.astype(int)
