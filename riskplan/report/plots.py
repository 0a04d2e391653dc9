"""Figures: a solved plan (like the paper's Figs. 2-4) and risk contours (Fig. RC1).

Plans show the expected path (exact moments), the obstacles at their expected parameters
(p(x, E[w], t) <= 0, red), the goal (green), a cloud of Monte Carlo samples and the
expected state at the snapshot step. Moving obstacles get one panel per snapshot time;
three position states give 3D panels.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from riskplan.spec.expressions import evaluate, symbols

SAMPLES_SHOWN = 2000


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def position_states(problem: Any) -> list[str]:
    """The states the obstacles and goal are drawn in: those they use, in declaration order
    (two or three of them)."""
    used: set[str] = set()
    for c in problem.constraints:
        used |= symbols(c.p.tree)
    states = [s for s in problem.states if s in used] or problem.states[:2]
    if len(states) < 2:
        states = (states + [s for s in problem.states if s not in states])[:2]
    return states[:3]


def _moves(problem: Any) -> bool:
    return any(symbols(c.p.tree) & {"t", "k"} for c in problem.constraints)


def snapshot_steps(T: int, moving: bool) -> list[int]:
    if not moving:
        return [T]
    steps = sorted({max(1, int(round(f * T))) for f in (0.3, 0.5, 0.7, 1.0)})
    return steps


def _field(problem: Any, tree: Any, grids: dict[str, np.ndarray], means: dict[str, float], k: int) -> np.ndarray:
    env = {"t": k * problem.dt, "k": float(k), "dt": problem.dt}
    env.update({p: d.mean for p, d in problem.parameters.items()})
    env.update(means)
    env.update(grids)
    value = evaluate(tree, env, np.sin, np.cos)
    shape = next(iter(grids.values())).shape
    return np.broadcast_to(value, shape)


def plot_plan(problem: Any, mean: np.ndarray, samples: np.ndarray, output: str, title: str = "") -> None:
    """``mean``: (T+1, n_states) expected states; ``samples``: (T+1, N, n_states)."""
    plt = _pyplot()
    axes_states = position_states(problem)
    idx = [problem.states.index(s) for s in axes_states]
    T = problem.steps
    steps = snapshot_steps(T, _moves(problem))
    three_d = len(axes_states) == 3
    cols = len(steps)
    fig = plt.figure(figsize=(4.2 * cols, 4.4))
    points = np.concatenate([mean[:, idx], samples[:, :, idx].reshape(-1, len(idx))])
    lo = np.percentile(points, 0.5, axis=0)
    hi = np.percentile(points, 99.5, axis=0)
    pad = 0.35 * (hi - lo).max() + 0.2
    lo, hi = lo - pad, hi + pad
    for panel, k in enumerate(steps):
        means = {s: float(mean[k, j]) for j, s in enumerate(problem.states)}
        if three_d:
            ax = fig.add_subplot(1, cols, panel + 1, projection="3d")
            _draw_3d(ax, problem, axes_states, idx, mean, samples, k, means, lo, hi)
        else:
            ax = fig.add_subplot(1, cols, panel + 1)
            _draw_2d(ax, problem, axes_states, idx, mean, samples, k, means, lo, hi)
        ax.set_title(f"t = {k * problem.dt:.2f} (k = {k})", fontsize=10)
    fig.suptitle(title or problem.name, fontsize=11)
    fig.tight_layout()
    fig.savefig(output, dpi=130)
    plt.close(fig)


def _draw_2d(ax, problem, names, idx, mean, samples, k, means, lo, hi) -> None:
    res = 300
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], res), np.linspace(lo[1], hi[1], res))
    grids = {names[0]: gx, names[1]: gy}
    for o in problem.obstacles:
        field = _field(problem, o.p.tree, grids, means, k)
        ax.contourf(gx, gy, field, levels=[-np.inf, 0], colors=["#d62728"], alpha=0.25)
        ax.contour(gx, gy, field, levels=[0], colors=["#d62728"], linewidths=1.2)
    if problem.goal is not None:
        field = _field(problem, problem.goal.p.tree, grids, means, problem.steps)
        ax.contour(gx, gy, field, levels=[0], colors=["#2ca02c"], linewidths=1.8)
    cloud = samples[k][:SAMPLES_SHOWN]
    ax.scatter(cloud[:, idx[0]], cloud[:, idx[1]], s=2, color="#1f77b4", alpha=0.35, linewidths=0)
    ax.plot(mean[:, idx[0]], mean[:, idx[1]], "k-", lw=1.4)
    ax.plot(mean[:, idx[0]], mean[:, idx[1]], "k.", ms=4)
    ax.plot(mean[k, idx[0]], mean[k, idx[1]], "^", color="#d62728", ms=9, mec="k")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])


def _draw_3d(ax, problem, names, idx, mean, samples, k, means, lo, hi) -> None:
    res = 28
    axes = [np.linspace(lo[i], hi[i], res + 1) for i in range(3)]
    centres = [0.5 * (a[1:] + a[:-1]) for a in axes]
    cx, cy, cz = np.meshgrid(*centres, indexing="ij")
    grids = {names[0]: cx, names[1]: cy, names[2]: cz}
    ex, ey, ez = np.meshgrid(*axes, indexing="ij")
    for o in problem.obstacles:
        filled = _field(problem, o.p.tree, grids, means, k) <= 0
        if filled.any():
            ax.voxels(ex, ey, ez, filled, facecolors="#d62728", edgecolor=None, alpha=0.25)
    if problem.goal is not None:
        filled = _field(problem, problem.goal.p.tree, grids, means, problem.steps) <= 0
        if filled.any():
            ax.voxels(ex, ey, ez, filled, facecolors="#2ca02c", edgecolor=None, alpha=0.3)
    cloud = samples[k][: SAMPLES_SHOWN // 2]
    ax.scatter(cloud[:, idx[0]], cloud[:, idx[1]], cloud[:, idx[2]], s=1, color="#1f77b4", alpha=0.3)
    ax.plot(mean[:, idx[0]], mean[:, idx[1]], mean[:, idx[2]], "k-", lw=1.4)
    ax.scatter([mean[k, idx[0]]], [mean[k, idx[1]]], [mean[k, idx[2]]], marker="^", color="#d62728", s=50)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_zlabel(names[2])


def plot_contours(result: dict[str, Any], output: str, title: str = "") -> None:
    """Fig. RC1: per risk level the true safe set (green), and the boundaries of the sets
    certified by VP (dashed) and Cantelli (solid)."""
    plt = _pyplot()
    levels = result["levels"]
    gx, gy = result["grid"]
    fig, axes = plt.subplots(1, len(levels), figsize=(4.2 * len(levels), 4.4), squeeze=False)
    for ax, level in zip(axes[0], levels):
        true_safe = result["true_risk"] <= level
        ax.contourf(gx, gy, true_safe.astype(float), levels=[0.5, 1.5], colors=["#2ca02c"], alpha=0.3)
        ax.contour(gx, gy, result["vp"] - level, levels=[0], colors=["k"], linestyles="--", linewidths=1.3)
        ax.contour(gx, gy, result["cantelli"] - level, levels=[0], colors=["k"], linestyles="-", linewidths=1.3)
        ax.set_title(f"risk {level:g}", fontsize=10)
        ax.set_aspect("equal")
        ax.set_xlabel(result["axes"][0])
        ax.set_ylabel(result["axes"][1])
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color="#2ca02c", alpha=0.3, label="true safe set"),
               Line2D([], [], color="k", ls="--", label="VP certified (outside)"),
               Line2D([], [], color="k", ls="-", label="Cantelli certified (outside)")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=9)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(output, dpi=130)
    plt.close(fig)
