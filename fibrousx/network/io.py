"""Networks on disk: one JSON file with the nodes, segments, fibre ids and
how the network was built."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fibrousx.network.graph import Network
from fibrousx.network.sizing import NetworkError
from fibrousx.results import write_json


def save(net: Network, path):
    write_json(path, {"kind": "fibrousx network", "width": net.width, "height": net.height,
                      "nodes": net.nodes, "edges": net.edges, "fibre": net.fibre, "info": net.info})


def load(path) -> Network:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise NetworkError(f"{path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise NetworkError(f"{path}: not JSON ({exc})") from None
    if data.get("kind") != "fibrousx network":
        raise NetworkError(f"{path}: not a network file (write one with `fibrousx network generate`)")
    nodes, edges = np.array(data["nodes"], dtype=float).reshape(-1, 2), np.array(data["edges"], dtype=int).reshape(-1, 2)
    if len(edges) and (edges.min() < 0 or edges.max() >= len(nodes)):
        raise NetworkError(f"{path}: a segment refers to a node that does not exist")
    return Network(nodes, edges, np.array(data["fibre"], dtype=int), float(data["width"]), float(data["height"]),
                   data.get("info", {}))
