"""Networks on disk: one JSON file with the nodes, segments, fibre ids and
how the network was built."""

from __future__ import annotations

import json

import numpy as np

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
        edges = np.array(data["edges"], dtype=int).reshape(-1, 2)
        fibre = np.array(data["fibre"], dtype=int).reshape(-1)
        width, height = float(data["width"]), float(data["height"])
    except KeyError as exc:
        raise NetworkError(f"{path}: missing {exc}") from None
    except (TypeError, ValueError) as exc:
        raise NetworkError(f"{path}: malformed network ({exc})") from None
    if not (np.all(np.isfinite(nodes)) and width > 0 and height > 0):
        raise NetworkError(f"{path}: coordinates and window must be finite, the window positive")
    if len(edges) and (edges.min() < 0 or edges.max() >= len(nodes)):
        raise NetworkError(f"{path}: a segment refers to a node that does not exist")
    if len(fibre) != len(edges):
        raise NetworkError(f"{path}: {len(fibre)} fibre ids for {len(edges)} segments")
    return Network(nodes, edges, fibre, width, height, data.get("info", {}))
