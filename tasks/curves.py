"""Training curves from `tools/train.py` output: `python tools/curves.py out=curves.png [csv=curves.csv] label=path ...`.

Each `label=path` is a run: its TensorBoard folder (read with tensorboard's event reader) or a saved copy of
train.py's console output (the `it N/M [...] | reward ... | ep len ... | lin vel ...` lines; useful when
only a job's log survived). Plots mean reward, mean episode length and the tracking_lin_vel episode term
against the iteration, one line per run, and optionally writes the numbers as one CSV.
"""

from __future__ import annotations

import csv
import os
import re

CONSOLE_FIELDS = {"reward": "Train/mean_reward", "ep len": "Train/mean_episode_length",
                  "lin vel": "Episode_Reward/tracking_lin_vel", "level": "Curriculum/terrain_level"}
_ITERATION = re.compile(r"^it (\d+)/\d+")


def read_console_log(path: str) -> dict[str, list[tuple[int, float]]]:
    """{tag: [(iteration, value), ...]} from train.py's console lines (carriage returns included)."""
    with open(path, encoding="utf-8", errors="replace") as f:
        text = f.read().replace("\r", "\n")
    series: dict[str, list[tuple[int, float]]] = {tag: [] for tag in CONSOLE_FIELDS.values()}
    for line in text.splitlines():
        match = _ITERATION.match(line.strip())
        if not match:
            continue
        it = int(match.group(1))
        for part in line.split("|")[1:]:
            part = part.strip()
            for label, tag in CONSOLE_FIELDS.items():
                if part.startswith(label + " "):
                    try:
                        series[tag].append((it, float(part[len(label) + 1:])))
                    except ValueError:
                        pass
    return {tag: values for tag, values in series.items() if values}


def read_tensorboard(folder: str) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: PLC0415

    acc = EventAccumulator(folder, size_guidance={"scalars": 0})
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in CONSOLE_FIELDS.values()
            if tag in acc.Tags().get("scalars", [])}


def read_run(path: str) -> dict[str, list[tuple[int, float]]]:
    if not os.path.exists(path):
        raise SystemExit(f"curves: no such file or folder {path!r}")
    series = read_tensorboard(path) if os.path.isdir(path) else read_console_log(path)
    if not series:
        raise SystemExit(f"curves: found no training scalars in {path!r}")
    return series


def plot(runs: dict[str, dict], out: str, title: str = "") -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    tags = [t for t in CONSOLE_FIELDS.values() if any(t in s for s in runs.values())]
    fig, axes = plt.subplots(1, len(tags), figsize=(4.2 * len(tags), 3.4), squeeze=False)
    for ax, tag in zip(axes[0], tags):
        for label, series in runs.items():
            if tag in series:
                its, values = zip(*series[tag])
                ax.plot(its, values, label=label, linewidth=1.0)
        ax.set_title(tag.split("/")[-1])
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    axes[0][0].legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def write_csv(runs: dict[str, dict], path: str) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run", "tag", "iteration", "value"])
        for label, series in runs.items():
            for tag, values in series.items():
                writer.writerows((label, tag, it, value) for it, value in values)


def main(argv: list[str]) -> int:
    out, csv_path, title, runs = None, None, "", {}
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep:
            raise SystemExit(f"curves: arguments are key=value, got {arg!r}")
        if key == "out":
            out = value
        elif key == "csv":
            csv_path = value
        elif key == "title":
            title = value
        else:
            runs[key] = read_run(value)
    if out is None or not runs:
        raise SystemExit("usage: python tools/curves.py out=curves.png [csv=curves.csv] [title=...] label=path ...")
    plot(runs, out, title)
    if csv_path:
        write_csv(runs, csv_path)
    print(f"wrote {out}" + (f" and {csv_path}" if csv_path else ""))
    return 0
