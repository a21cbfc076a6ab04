"""Regenerate the small example topology files in this folder.

Run from the repository root::

    python topologies/make_examples.py

The outputs are deterministic (fixed seeds), so re-running reproduces them exactly.
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np

from wospp_des.topology import grid, random_disc, two_clusters

HERE = Path(__file__).resolve().parent


def write_graphml_with_xy(g: nx.Graph, path: Path) -> None:
    """Write ``g`` as GraphML with ``pos`` split into numeric ``x``/``y`` attributes.

    Parameters
    ----------
    g
        Graph with ``pos`` on every node.
    path
        Output file.
    """
    h = nx.Graph() if not g.is_directed() else nx.DiGraph()
    h.graph.update({k: v for k, v in g.graph.items() if isinstance(v, str | int | float)})
    for node, data in g.nodes(data=True):
        x, y = data["pos"]
        h.add_node(node, x=round(x, 6), y=round(y, 6))
    h.add_edges_from(g.edges(data=True))
    nx.write_graphml(h, path)


def main() -> None:
    """Write the example files."""
    # The paper's swarm (figure 8): 50 agents in a disc of radius 3.34 (units of r).
    disc = random_disc(50, 3.34, rng=np.random.default_rng(1))
    disc.graph["name"] = "random_disc n=50 radius=3.34 seed=1"
    write_graphml_with_xy(disc, HERE / "random_disc_n50.graphml")

    # A 5 x 5 grid with per-link loss and delay, as an edge list with key=value fields.
    g = grid(5, 5)
    rng = np.random.default_rng(2)
    lines = ["# 5 x 5 grid, unit spacing (ids row * 5 + col); per-link p_loss and delay"]
    for u, v in sorted(g.edges):
        p_loss = round(float(rng.uniform(0.0, 0.3)), 3)
        delay = int(rng.integers(0, 3))
        lines.append(f"{u} {v} p_loss={p_loss} delay={delay}")
    (HERE / "grid_5x5_lossy.edgelist").write_text("\n".join(lines) + "\n")

    # Two rooms of 20 agents: positions only, use with a range r (kind positions_csv).
    rooms = two_clusters(20, 20, 1.6, 3.6, rng=np.random.default_rng(3), require="joined")
    rows = ["id,x,y"] + [f"{node},{x:.4f},{y:.4f}" for node, (x, y) in rooms.nodes(data="pos")]
    (HERE / "two_rooms_positions.csv").write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
