"""Reports: markdown tables of means with intervals, and the figures (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

from planning.safeio import write_atomic



def save_figure(fig, path, *, dpi: int) -> Path:
    """Save a matplotlib figure atomically (`planning.safeio.write_atomic`): the format from
    the file's suffix; an interrupted run never leaves half a PNG."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png", dpi=dpi)
    write_atomic(path, buf.getvalue(), what="the figure")
    return Path(path)

def fmt_ci(e: dict, digits: int = 2) -> str:
    """`mean [low, high]` of a result entry ({'runs', 'mean', 'ci_low', 'ci_high'}); '-' without runs."""
    if not e.get("runs"):
        return "-"
    return f"{e['mean']:.{digits}f} [{e['ci_low']:.{digits}f}, {e['ci_high']:.{digits}f}]"


def results_table(entries: list[dict], row_field: str, row_title: str, col_field: str = "variant") -> list[str]:
    """Markdown lines: one row per distinct `row_field`, one column per distinct `col_field`
    (first-seen order), cells `mean [low, high]`."""
    cols = list(dict.fromkeys(e[col_field] for e in entries))
    rows = list(dict.fromkeys(e[row_field] for e in entries))
    cell = {(e[row_field], e[col_field]): e for e in entries}
    lines = [f"| {row_title} | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for r in rows:
        lines.append(f"| {r} | " + " | ".join(fmt_ci(cell[(r, c)]) if (r, c) in cell else "-" for c in cols) + " |")
    return lines


def markdown_table(headers: list[str], rows: list[list], align: str | None = None) -> list[str]:
    """Markdown lines of a plain table; `align` one character per column ('l' or 'r')."""
    align = align or "l" * len(headers)
    sep = ["---:" if a == "r" else "---" for a in align]
    return ["| " + " | ".join(headers) + " |", "| " + " | ".join(sep) + " |"] + [
        "| " + " | ".join(str(c) for c in row) + " |" for row in rows]


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def errorbar_figure(entries: list[dict], row_field: str, title: str, path: Path, width: float,
                    col_field: str = "variant", ylabel: str = "total reward (mean, bootstrap 95% CI)") -> Path:
    """Means with their intervals: one x position per distinct `row_field`, one marker series
    per `col_field`; a dashed line before a last 'all' column (the pooled one)."""
    plt = pyplot()
    rows = list(dict.fromkeys(e[row_field] for e in entries))
    cols = list(dict.fromkeys(e[col_field] for e in entries))
    cell = {(e[row_field], e[col_field]): e for e in entries}
    fig, ax = plt.subplots(figsize=(width, 4.5))
    n = len(cols)
    for j, v in enumerate(cols):
        xs, ys, lo, hi = [], [], [], []
        for i, r in enumerate(rows):
            e = cell.get((r, v))
            if e and e["runs"]:
                xs.append(i + (j - (n - 1) / 2) * 0.8 / n)
                ys.append(e["mean"])
                lo.append(e["mean"] - e["ci_low"])
                hi.append(e["ci_high"] - e["mean"])
        ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o", capsize=3, markersize=4, label=v)
    if "all" in rows and rows[-1] == "all" and len(rows) > 1:  # the pooled column
        ax.axvline(len(rows) - 1.5, color="grey", linestyle="--", linewidth=0.8)
    ax.set_xticks(range(len(rows)))
    tilt = len(rows) > 6 or max(len(str(r)) for r in rows) > 12
    ax.set_xticklabels(rows, rotation=25 if tilt else 0, ha="right" if tilt else "center", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return Path(path)
