"""What every figure shares: the backend, K colours and writing a PNG whole."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from tendon_rl.files import write_figure


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed). Imported here, not at the
    top: matplotlib is slow to import and only drawing needs it."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401  (matplotlib.ticker.MaxNLocator)
    import matplotlib.transforms  # noqa: F401  (blended_transform_factory)

    return plt


def save_fig(fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` as a PNG, whole or not at all, and close it."""
    import matplotlib.pyplot as plt

    try:
        write_figure(path, fig, dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)
    return path


def k_colors(ks: Sequence[float]):
    """A viridis colour per stiffness, by rank (K values are unevenly spaced)."""
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    n = len(ks)
    return {k: cmap(i / max(n - 1, 1) * 0.9) for i, k in enumerate(ks)}
