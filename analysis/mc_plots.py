"""Plots of a Monte Carlo campaign, drawn from its records and report (never inside a run)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import mc_scenarios as S
from .plotting import pyplot

LABELS = {"rise_time_s": "rise time (s)", "peak_time_s": "peak time (s)", "overshoot_pct": "overshoot (%)",
          "settling_time_s": "2 % settling (s)", "steady_state_error_pct": "steady-state error (%)",
          "xtrack_rms_m": "cross-track RMS (m)", "xtrack_max_m": "cross-track max (m)",
          "alt_err_rms_m": "altitude error RMS (m)", "battery_left_pct": "battery left (%)",
          "duration_s": "duration (s)", "completed": "completed (0/1)", "crashed": "crashed (0/1)"}


def _finite(records: list[dict], key: str) -> tuple[list[float], int]:
    """The metric's values where reached, and how many runs did not reach it."""
    vals, missing = [], 0
    for r in records:
        if not r["ok"]:
            continue
        v = r["outcome"].get(key)
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            missing += 1
        else:
            vals.append(float(v))
    return vals, missing


def histograms(report: dict, records: list[dict], out: Path) -> str:
    plt = pyplot()
    if report["scenario"] == "step-response":
        rows = [(loop, [(f"{loop}.{m}", m, report["metrics"][loop][m]) for m in S.METRICS]) for loop in S.LOOPS]
    else:
        rows = [("mission", [(k, k, report["outcomes"][k]) for k in
                             ("xtrack_rms_m", "xtrack_max_m", "alt_err_rms_m", "battery_left_pct", "duration_s")])]
    ncol = max(len(cells) for _, cells in rows)
    fig, axes = plt.subplots(len(rows), ncol, figsize=(3.0 * ncol, 2.5 * len(rows)), squeeze=False)
    if report["scenario"] != "step-response":  # outcomes of the runs that did not crash
        records = [r for r in records if r["ok"] and not r["outcome"]["crashed"]]
    for i, (name, cells) in enumerate(rows):
        for j, (key, metric, e) in enumerate(cells):
            ax = axes[i][j]
            vals, missing = _finite(records, key)
            if vals:
                ax.hist(vals, bins=30, color="tab:blue", alpha=0.8)
            for label, v, style in (("paper", e.get("paper"), "--"), ("limit", e.get("limit"), ":"),
                                    ("nominal", e.get("nominal"), "-")):
                if v is not None:
                    ax.axvline(v, color={"paper": "tab:green", "limit": "tab:red", "nominal": "k"}[label],
                               ls=style, lw=1.2, label=label)
            title = f"{name}: {LABELS[metric]}" if report["scenario"] == "step-response" else LABELS[metric]
            ax.set_title(title + (f"\n{missing} runs not reached" if missing else ""), fontsize=8)
            ax.tick_params(labelsize=7)
            if i == 0 and j == 0 and report["scenario"] == "step-response":
                ax.legend(fontsize=6)
    fig.suptitle(f"{report['runs']} runs, seed {report['seed']}: {report['scenario']}", fontsize=10)
    fig.tight_layout()
    path = out / "histograms.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return str(path)


def tornado(report: dict, outputs: list[str], path: Path, title: str, top: int = 8) -> str:
    """Rank correlation of the strongest inputs with each output, largest at the top; the grey band
    is +-2/sqrt(n), what chance alone reaches."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(outputs), figsize=(2.9 * len(outputs), 3.4), squeeze=False)
    n = report["runs"] - len(report["failed"])
    noise = 2.0 / math.sqrt(max(n, 1))
    for ax, out in zip(axes[0], outputs):
        rows = report["sensitivity"].get(out, [])[:top][::-1]
        if rows:
            rho = np.array([d["rho"] for d in rows])
            ax.barh(range(len(rows)), rho, color=["tab:red" if v > 0 else "tab:blue" for v in rho])
            ax.set_yticks(range(len(rows)))
            ax.set_yticklabels([d["input"] for d in rows], fontsize=7)
        else:
            ax.text(0.5, 0.5, "constant: no ranking", ha="center", va="center", transform=ax.transAxes, fontsize=8)
            ax.set_yticks([])
        ax.axvspan(-noise, noise, color="0.85", zorder=0)
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlim(-1.0, 1.0)
        ax.set_title(LABELS[out.split(".")[-1]], fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
        ax.set_xlabel("Spearman rho", fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return str(path)


def plot_campaign(report: dict, records: list[dict], out_dir) -> list[str]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [histograms(report, records, out)]
    if report["scenario"] == "step-response":
        for loop in S.LOOPS:
            files.append(tornado(report, [f"{loop}.{m}" for m in S.METRICS], out / f"tornado_{loop}.png",
                                 f"{loop} step: what moves each metric ({report['runs']} runs)"))
    else:
        files.append(tornado(report, list(report["sensitivity"]), out / "tornado.png",
                             f"mission: what moves each outcome ({report['runs']} runs; errors and battery "
                             "over the runs that did not crash)"))
    return files


def plot_replay(record: dict, out_dir) -> list[str]:
    """One replayed run's three step responses (the record must hold its series)."""
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    scale = {"airspeed": (1.0, "m/s"), "course": (180.0 / math.pi, "deg"), "altitude": (1.0, "m")}
    for ax, loop in zip(axes, S.LOOPS):
        run = record["series"][loop]
        k, unit = scale[loop]
        ax.plot(run.t, [(y - run.y0) * k for y in run.y], label="response")
        ax.axhline((run.y1 - run.y0) * k, color="k", ls=":", label="command")
        ax.set_xlabel("time from the step (s)")
        ax.set_ylabel(f"{loop} change ({unit})")
        ax.grid(alpha=0.3)
        ax.set_title(loop)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"run {record['run']}, campaign seed {record['seed']}")
    fig.tight_layout()
    path = out / f"replay_{record['run']}.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [str(path)]
