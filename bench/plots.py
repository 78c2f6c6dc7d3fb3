"""The results page's figures and tables, from the benchmark JSON in docs/results/ (issue #48).

Run: .venv/bin/python bench/plots.py [--results docs/results] [--images docs/images]
Reads what these wrote:
  lafan1_protocol.json  tweenkit benchmark --methods zerovel,slerp,cubic,twtr --lengths 5,15,30,45 --report ...
  shared_assets.json    bench/twtr_assets.py --json ...
  speed_lengths.json    bench/speed_lengths.py --json ...
and writes, for each, an SVG figure into ``--images`` and the same numbers as a Markdown table
into ``--results`` (``docs/benchmarks.md`` includes the tables), so the two cannot disagree.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("svg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
METHODS = ("zerovel", "slerp", "cubic", "twtr")
COLOURS = {"zerovel": "#9e9e9e", "slerp": "#1f77b4", "cubic": "#2ca02c", "twtr": "#d62728"}
plt.rcParams.update({"svg.hashsalt": "tweenkit", "font.size": 9})


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, metadata={"Date": None})
    plt.close(fig)


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def lafan1_protocol(data: dict, images: Path) -> str:
    """L2P and L2Q against the transition length, one line per method."""
    lengths = [str(n) for n in data["lengths"]]
    methods = [m for m in METHODS if m in data["results"]]
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3))
    for ax, figure in zip(axes, ("l2p", "l2q")):
        for m in methods:
            ax.plot([int(n) for n in lengths], [data["results"][m][n][figure] for n in lengths], "o-", label=m, color=COLOURS[m])
        ax.set(xlabel="transition length (frames)", ylabel=figure.upper(), xticks=[int(n) for n in lengths])
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(f"LaFAN1 protocol, Bandai-Namco test split ({data['windows']['test']} windows)")
    _save(fig, images / "plot_lafan1_protocol.svg")
    header = ["method"] + [f"L2P {n}" for n in lengths] + [f"L2P / SLERP {n}" for n in lengths] + [f"L2Q {n}" for n in lengths]
    rows = []
    for m in methods:
        r = data["results"][m]
        s = data["results"]["slerp"]
        rows.append(
            [m]
            + [f"{r[n]['l2p']:.3f}" for n in lengths]
            + [f"{r[n]['l2p'] / s[n]['l2p']:.3f}" for n in lengths]
            + [f"{r[n]['l2q']:.3f}" for n in lengths]
        )
    return _table(header, rows)


def shared_assets(data: dict, images: Path) -> str:
    """TWTR's and cubic's joint error over SLERP's on each shared character (geometric mean over the key spacings)."""
    import numpy as np

    clips = sorted({r["clip"] for r in data["rows"]})
    twtr = [float(np.exp(np.mean([np.log(r["ratio"]) for r in data["rows"] if r["clip"] == c]))) for c in clips]
    cubic = [float(np.exp(np.mean([np.log(r["cubic_ratio"]) for r in data["rows"] if r["clip"] == c]))) for c in clips]
    fig, ax = plt.subplots(figsize=(7.5, 0.22 * len(clips) + 1.2))
    y = np.arange(len(clips))
    ax.barh(y - 0.2, twtr, 0.4, label="twtr", color=COLOURS["twtr"])
    ax.barh(y + 0.2, cubic, 0.4, label="cubic", color=COLOURS["cubic"])
    ax.axvline(1.0, color="black", lw=0.8)
    ax.set(
        yticks=y,
        yticklabels=[c[:40] for c in clips],
        xlabel="joint error / SLERP's (geometric mean over keys every 5, 10, 15, 30)",
    )
    ax.invert_yaxis()
    ax.legend(loc="lower right")
    ax.grid(axis="x", alpha=0.3)
    _save(fig, images / "plot_shared_assets.svg")
    spacings = sorted({int(r["every"]) for r in data["rows"]})
    by_spacing = [
        [f"every {e}", str(sum(r["every"] == e for r in data["rows"]))]
        + [
            f"{float(np.exp(np.mean([np.log(r[k]) for r in data['rows'] if r['every'] == e]))):.3f}"
            for k in ("ratio", "cubic_ratio")
        ]
        for e in spacings
    ]
    every_clip = [[c[:40], f"{t:.3f}", f"{k:.3f}"] for c, t, k in zip(clips, twtr, cubic)]
    return (
        _table(["keys", "runs", "twtr / slerp", "cubic / slerp"], by_spacing)
        + "\n"
        + _table(["clip", "twtr / slerp", "cubic / slerp"], every_clip)
    )


def speed_lengths(data: dict, images: Path) -> str:
    """Frames completed per second against the clip's length, one line per method."""
    methods = [m for m in ("slerp", "cubic", "twtr") if any(r["method"] == m for r in data["rows"])]
    lengths = sorted({r["frames"] for r in data["rows"]})
    by = {(r["method"], r["frames"]): r for r in data["rows"]}
    fig, ax = plt.subplots(figsize=(5, 3))
    for m in methods:
        ax.plot(lengths, [by[m, n]["frames_per_second"] for n in lengths], "o-", label=m, color=COLOURS[m])
    ax.set(xscale="log", yscale="log", xlabel="clip length (frames)", ylabel="frames completed per second")
    ax.set_title(f"complete, keys every 10, {data['joints']} joints ({data['machine']}, 2 cores)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    _save(fig, images / "plot_speed_lengths.svg")
    rows = [
        [str(n)]
        + [f"{by[m, n]['seconds']:.3f}" for m in methods]
        + [f"{by['twtr', n]['seconds'] / by['slerp', n]['seconds']:.2f}"]
        for n in lengths
    ]
    return _table(["frames"] + [f"{m} s" for m in methods] + ["twtr / slerp"], rows)


MAKERS = {"lafan1_protocol": lafan1_protocol, "shared_assets": shared_assets, "speed_lengths": speed_lengths}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--results", type=Path, default=ROOT / "docs" / "results")
    ap.add_argument("--images", type=Path, default=ROOT / "docs" / "images")
    ap.add_argument("--tables", type=Path, default=None, help="where the Markdown tables go (default: --results)")
    args = ap.parse_args()
    tables = args.tables or args.results
    args.images.mkdir(parents=True, exist_ok=True)
    tables.mkdir(parents=True, exist_ok=True)
    for name, make in MAKERS.items():
        table = make(json.loads((args.results / f"{name}.json").read_text()), args.images)
        (tables / f"{name}.md").write_text(table)
        print(f"{name}: {args.images / ('plot_' + name + '.svg')}, {tables / (name + '.md')}")


if __name__ == "__main__":
    main()
