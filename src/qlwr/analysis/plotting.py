"""The one place matplotlib is imported and set to its headless backend, and the
drawing that every figure of an arena shares (its layers and :func:`draw_arena`)."""

from __future__ import annotations

from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the ``Agg`` backend (figures are written to files)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


ZORDER_FLOOR = 0.0
ZORDER_DATA = 1.0
"""Layer for what is drawn on the floor (a heat map's ``imshow``): above the floor,
below the obstacles and the wall's outline, so it can never be hidden by them."""
ZORDER_OBSTACLES = 2.0


def draw_arena(ax, arena, fill: str = "#b4b4bc") -> None:
    """Draw an arena's wall and obstacles on a matplotlib axis.

    The floor lies at :data:`ZORDER_FLOOR`; the obstacles and the wall's outline at
    :data:`ZORDER_OBSTACLES`, above anything drawn at :data:`ZORDER_DATA`.
    """
    from matplotlib.patches import Polygon

    ax.add_patch(
        Polygon(arena.wall, closed=True, facecolor="#fbfbf7", edgecolor="none", zorder=ZORDER_FLOOR)
    )
    ax.add_patch(
        Polygon(arena.wall, closed=True, fill=False, edgecolor="k", lw=1.2, zorder=ZORDER_OBSTACLES)
    )
    for poly in arena.obstacles:
        ax.add_patch(
            Polygon(
                poly, closed=True, facecolor=fill, edgecolor="k", lw=0.8, zorder=ZORDER_OBSTACLES
            )
        )
    xmin, ymin, xmax, ymax = arena.bounds
    ax.set_xlim(xmin - 0.1, xmax + 0.1)
    ax.set_ylim(ymin - 0.1, ymax + 0.1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


__all__ = ["ZORDER_DATA", "ZORDER_FLOOR", "ZORDER_OBSTACLES", "draw_arena", "pyplot"]
