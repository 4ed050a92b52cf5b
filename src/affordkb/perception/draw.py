"""Pictures of a scene graph: the camera image with boxes, labels, relations and risk, and the graph."""

from __future__ import annotations

from pathlib import Path

from affordkb.perception.frame import RGBDFrame
from affordkb.perception.scene_graph import SceneGraph

RELATION_COLOURS = {"on": "tab:blue", "supporting": "tab:cyan", "in": "tab:green", "inside": "darkgreen",
                    "above": "tab:purple", "beside": "tab:gray", "alignedWith": "tab:olive"}


def draw(frame: RGBDFrame, graph: SceneGraph, path: str | Path, title: str = "") -> Path:
    """Write a PNG with two panels: the annotated camera image and a drawing of the graph."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import networkx as nx
    from matplotlib import cm, colors

    risk_cmap, norm = matplotlib.colormaps["autumn_r"], colors.Normalize(0.0, 1.0)
    risk_of = {e.target: e.risk for e in graph.risks}
    centre = {}
    fig, (ax, gx) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.1, 1]})
    ax.imshow(frame.rgb if frame.rgb is not None else frame.depth, cmap=None if frame.rgb is not None else "gray")
    for o in graph.objects:
        x0, y0, x1, y1 = o.box
        sources = {e.source for e in graph.risks}
        c = risk_cmap(norm(risk_of[o.name])) if o.name in risk_of else ("lime" if o.name in sources else "white")
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color=c, lw=2))
        tag = f"{o.name}" + (f"  rho={risk_of[o.name]:.2f}" if o.name in risk_of else "")
        ax.text(x0, y0 - 2, tag, color="black", fontsize=7, bbox={"facecolor": c, "alpha": 0.8, "pad": 1, "lw": 0})
        centre[o.name] = ((x0 + x1) / 2, (y0 + y1) / 2)
    for a, prop, b in graph.relations:
        name = str(prop).split("#")[1]
        if a in centre and b in centre and name in RELATION_COLOURS:
            (xa, ya), (xb, yb) = centre[a], centre[b]
            style = {"arrowstyle": "->", "color": RELATION_COLOURS[name], "lw": 1}
            ax.annotate("", (xb, yb), (xa, ya), arrowprops=style)
    ax.set_title(title or f"{len(graph.objects)} objects, {graph.triplets()} triplets (t={graph.time:g} s)")
    ax.axis("off")

    g = nx.MultiDiGraph()
    for o in graph.objects:
        g.add_node(o.name)
    for a, prop, b in graph.relations:
        name = str(prop).split("#")[1]
        if name in RELATION_COLOURS and a in centre and b in centre:
            g.add_edge(a, b, label=name, colour=RELATION_COLOURS[name])
    pos = nx.spring_layout(g, seed=1) if len(g) else {}
    nx.draw_networkx_nodes(g, pos, ax=gx, node_color="lightsteelblue", node_size=900)
    nx.draw_networkx_labels(g, pos, ax=gx, font_size=7)
    for u, v, d in g.edges(data=True):
        nx.draw_networkx_edges(g, pos, [(u, v)], ax=gx, edge_color=d["colour"], arrows=True,
                               connectionstyle="arc3,rad=0.1")
    for e in graph.risks:
        if e.source in pos and e.target in pos:
            nx.draw_networkx_edges(g, pos, [(e.source, e.target)], ax=gx, edge_color=[risk_cmap(norm(e.risk))],
                                   width=1 + 4 * e.risk, style="dashed", arrows=True)
    handles = [plt.Line2D([], [], color=c, label=n) for n, c in RELATION_COLOURS.items()]
    handles.append(plt.Line2D([], [], color="red", ls="--", label="collision risk (colour = rho)"))
    gx.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(-0.02, 1.0), framealpha=0.6)
    gx.set_title("scene graph")
    gx.axis("off")
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap=risk_cmap), ax=gx, fraction=0.03, label="rho (eq. 2)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
