"""One figure style, sized for a two-column IEEE paper, and saving a figure with its data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..numtext import exact

COLUMN_WIDTH = 3.5  # [in] one IEEE column
TEXT_WIDTH = 7.16  # [in] both columns
RC = {
    "font.family": "serif",
    "font.size": 8,
    "axes.labelsize": 8,
    "axes.titlesize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "lines.linewidth": 1.0,
    "axes.grid": True,
    "grid.linewidth": 0.4,
    "grid.alpha": 0.5,
    "savefig.dpi": 300,
    "pdf.fonttype": 42,  # embedded TrueType: editable text in the PDF
    "svg.hashsalt": "hqpbench",
}


def pyplot():
    """matplotlib's pyplot on the headless Agg backend with the style applied."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(RC)
    return plt


def write_columns(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Columns of unequal length are padded with empty cells; floats as the shortest round-trip text (repr)."""
    names = list(columns)
    arrays = [np.asarray(columns[n]).reshape(-1) for n in names]
    rows = max((len(a) for a in arrays), default=0)
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for i in range(rows):
            cells = []
            for a in arrays:
                if i >= len(a):
                    cells.append("")
                elif isinstance(a[i], str):
                    cells.append(a[i])
                else:
                    cells.append(exact(a[i]))
            f.write(",".join(cells) + "\n")


def save(fig, out_dir: Path, name: str, formats, columns: dict[str, np.ndarray]) -> list[Path]:
    """Write NAME.<fmt> for each format and NAME.csv with the plotted data."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in formats:
        path = out_dir / f"{name}.{fmt}"
        metadata = {"CreationDate": None} if fmt == "pdf" else ({"Software": None} if fmt == "png" else None)
        fig.savefig(path, format=fmt, bbox_inches="tight", metadata=metadata)
        written.append(path)
    csv = out_dir / f"{name}.csv"
    write_columns(csv, columns)
    written.append(csv)
    pyplot().close(fig)
    return written
