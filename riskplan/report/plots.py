"""Figures: a solved plan (like the paper's Figs. 2-4) and risk contours (Fig. RC1).

Plans show the expected path (exact moments) over the Monte Carlo samples of every step,
the obstacles at their expected parameters (p(x, E[w], t) <= 0, red) with their boundary
over parameter draws, the goal (green), and a panel of each obstacle's certified bound
against its Monte Carlo frequency per step; three position states give a 3D view.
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


def _field(problem: Any, tree: Any, grids: dict[str, np.ndarray], means: dict[str, float], k: int) -> np.ndarray:
    env = {"t": k * problem.dt, "k": float(k), "dt": problem.dt}
    env.update({p: d.mean for p, d in problem.parameters.items()})
    env.update(means)
    env.update(grids)
    value = evaluate(tree, env, np.sin, np.cos)
    shape = next(iter(grids.values())).shape
    return np.broadcast_to(value, shape)


def plot_plan(problem: Any, mean: np.ndarray, samples: np.ndarray, output: str, title: str = "",
              risk_bounds: dict[str, Any] | None = None, counts: Any = None) -> None:
    """Save :func:`plan_figure` to ``output``."""
    plt = _pyplot()
    fig = plan_figure(problem, mean, samples, title, risk_bounds, counts)
    fig.savefig(output, dpi=150)
    plt.close(fig)


def plan_figure(problem: Any, mean: np.ndarray, samples: np.ndarray, title: str = "",
                risk_bounds: dict[str, Any] | None = None, counts: Any = None) -> Any:
    """A plan as one figure: the whole expected path (exact moments) over the Monte Carlo
    sample cloud of every step (coloured by time), the obstacles at their expected
    parameters with the spread of their boundary over parameter draws (moving ones at a few
    times, coloured alike), the goal; in 3D, smooth surfaces. Beside it, when bounds or
    counts are given, the risk per step: each obstacle's certified bound (line) and its
    Monte Carlo frequency with the 99.9% interval, on a log axis, against its risk.
    ``mean``: (T+1, n_states) expected states; ``samples``: (T+1, N, n_states)."""
    plt = _pyplot()
    names = position_states(problem)
    idx = [problem.states.index(s) for s in names]
    three_d = len(names) == 3
    with_risk = bool(problem.obstacles) and (risk_bounds is not None or counts is not None)
    fig = plt.figure(figsize=(12.5 if with_risk else 7.0, 5.6))
    grid = fig.add_gridspec(1, 2 if with_risk else 1, width_ratios=[1.25, 1] if with_risk else [1])
    ax = fig.add_subplot(grid[0, 0], projection="3d" if three_d else None)
    lo, hi = _extent(mean[:, idx], samples[:, :, idx])
    times = problem.steps
    colours = plt.get_cmap("viridis")
    shown = max(1, SAMPLES_SHOWN // (times + 1))
    for k in range(times + 1):
        cloud = samples[k][:shown][:, idx]
        colour = colours(k / max(times, 1))
        ax.scatter(*cloud.T, s=3 if not three_d else 5, color=colour, alpha=0.3 if not three_d else 0.5,
                   linewidths=0, label=f"samples k={k}")
    if three_d:
        _obstacles_3d(ax, problem, names, mean, lo, hi, colours)
    else:
        _obstacles_2d(ax, problem, names, mean, lo, hi, colours)
    ax.plot(*mean[:, idx].T, "k-", lw=1.6, label="expected path")
    ax.plot(*mean[:, idx].T, "k.", ms=4)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    if three_d:
        ax.set_zlim(lo[2], hi[2])
        ax.set_zlabel(names[2])
        ax.set_box_aspect(tuple(float(v) for v in (hi - lo)))
    else:
        ax.set_aspect("equal")
    sm = plt.cm.ScalarMappable(cmap=colours, norm=plt.Normalize(0, times * problem.dt))
    fig.colorbar(sm, ax=ax, shrink=0.75, pad=0.02, label="t")
    ax.set_title("plan: expected path and Monte Carlo samples", fontsize=10)
    if with_risk:
        _risk_panel(fig.add_subplot(grid[0, 1]), problem, risk_bounds, counts)
    fig.suptitle(title or problem.name, fontsize=11)
    fig.tight_layout()
    return fig


def _extent(path: np.ndarray, cloud: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    points = np.concatenate([path, cloud.reshape(-1, path.shape[1])])
    lo, hi = np.percentile(points, 0.5, axis=0), np.percentile(points, 99.5, axis=0)
    pad = 0.3 * float((hi - lo).max()) + 0.15
    return lo - pad, hi + pad


def _draw_times(problem: Any) -> list[int]:
    """Static obstacles are drawn once; moving ones at four times."""
    if not _moves(problem):
        return [problem.steps]
    return sorted({max(1, int(round(f * problem.steps))) for f in (0.25, 0.5, 0.75, 1.0)})


def _parameter_draws(problem: Any, count: int = 24, seed: int = 0) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    draws = {p: d.sample(rng, count) for p, d in problem.parameters.items()}
    return [{p: float(v[i]) for p, v in draws.items()} for i in range(count)] if draws else []


def _obstacles_2d(ax, problem, names, mean, lo, hi, colours) -> None:
    res = 300
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], res), np.linspace(lo[1], hi[1], res))
    grids = {names[0]: gx, names[1]: gy}
    draws = _parameter_draws(problem)
    moving = _moves(problem)
    for k in _draw_times(problem):
        means = {s: float(mean[k, j]) for j, s in enumerate(problem.states)}
        edge = colours(k / max(problem.steps, 1)) if moving else "#d62728"
        for o in problem.obstacles:
            field = _field(problem, o.p.tree, grids, means, k)
            ax.contourf(gx, gy, field, levels=[-np.inf, 0], colors=["#d62728"], alpha=0.18)
            ax.contour(gx, gy, field, levels=[0], colors=[edge], linewidths=1.4)
            for draw in draws:  # the boundary's spread over the uncertain parameters
                spread = _field(problem, o.p.tree, {**grids}, {**means, **draw}, k)
                ax.contour(gx, gy, spread, levels=[0], colors=["#d62728"], linewidths=0.4, alpha=0.25)
    if problem.goal is not None:
        field = _field(problem, problem.goal.p.tree, grids, {}, problem.steps)
        ax.contour(gx, gy, field, levels=[0], colors=["#2ca02c"], linewidths=2.0)


def _obstacles_3d(ax, problem, names, mean, lo, hi, colours) -> None:
    moving = _moves(problem)
    for k in _draw_times(problem):
        means = {s: float(mean[k, j]) for j, s in enumerate(problem.states)}
        colour = colours(k / max(problem.steps, 1)) if moving else "#d62728"
        for o in problem.obstacles:
            surface = _star_surface(problem, o.p.tree, names, means, k, lo, hi)
            if surface is not None:
                ax.plot_surface(*surface, color=colour, alpha=0.22, linewidth=0, antialiased=True, shade=True)
    if problem.goal is not None:
        surface = _star_surface(problem, problem.goal.p.tree, names, {}, problem.steps, lo, hi)
        if surface is not None:
            ax.plot_surface(*surface, color="#2ca02c", alpha=0.3, linewidth=0, antialiased=True)


def _star_surface(problem, tree, names, means, k, lo, hi, res: int = 40):
    """The set {p <= 0} as a smooth surface: from its deepest point on a coarse grid, the
    radius where p crosses 0 along each direction (exact for balls and ellipsoids, and for
    any set star-shaped about that point); None if the set is not in view."""
    axes = [np.linspace(lo[i], hi[i], 24) for i in range(3)]
    cx, cy, cz = np.meshgrid(*axes, indexing="ij")
    coarse = _field(problem, tree, {names[0]: cx, names[1]: cy, names[2]: cz}, means, k)
    if not (coarse <= 0).any():
        return None
    at = np.unravel_index(int(np.argmin(coarse)), coarse.shape)
    centre = np.array([axes[i][at[i]] for i in range(3)])
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, res), np.linspace(0, np.pi, res // 2))
    directions = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    reach = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
    low, high = np.zeros(u.shape), np.full(u.shape, reach)
    for _ in range(40):
        mid = 0.5 * (low + high)
        points = centre + mid[..., None] * directions
        value = _field(problem, tree, {names[j]: points[..., j] for j in range(3)}, means, k)
        inside = value <= 0
        low, high = np.where(inside, mid, low), np.where(inside, high, mid)
    points = centre + low[..., None] * directions
    return points[..., 0], points[..., 1], points[..., 2]


def _risk_panel(ax, problem, risk_bounds, counts) -> None:
    from riskplan.verify.binomial import clopper_pearson

    T = problem.steps
    steps = np.arange(1, T + 1)
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"]
    for i, o in enumerate(problem.obstacles):
        colour = palette[i % len(palette)]
        bounds = (risk_bounds or {}).get("obstacles", {}).get(o.name) if risk_bounds else None
        if bounds is not None:
            ax.plot(steps, np.maximum(np.asarray(bounds, dtype=float), 1e-12), "-", color=colour, lw=1.6,
                    label=f"{o.name}: certified bound ({o.bound})")
        if counts is not None:
            n = counts.samples
            hits = np.asarray(counts.obstacle_hits[o.name][1:], dtype=float)
            cis = np.array([clopper_pearson(int(h), n) for h in hits])
            x = steps + 0.12 * (i - (len(problem.obstacles) - 1) / 2)   # side by side, not on top
            seen = hits > 0
            if seen.any():
                measured = hits[seen] / n
                ax.errorbar(x[seen], measured, yerr=[measured - np.maximum(cis[seen, 0], 1e-12),
                                                     cis[seen, 1] - measured],
                            fmt="o", ms=3.5, color=colour, elinewidth=0.8, capsize=1.5, gid=f"mc:{o.name}")
            if (~seen).any():  # no hits: only the interval's upper end is known
                ax.plot(x[~seen], cis[~seen, 1], "v", ms=4, color=colour, alpha=0.7, gid=f"nohits:{o.name}")
    for risk in sorted({o.risk for o in problem.obstacles}):
        ax.axhline(risk, color="k", ls="--", lw=1.0)
        ax.text(T + 0.6, risk * 1.15, f"risk {risk:g}", va="bottom", fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("step k")
    ax.set_ylabel("Prob(collision) at step k")
    ax.set_xlim(0.5, T + 2.5)
    ax.set_title("risk per step: bound against Monte Carlo", fontsize=10)
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    if counts is not None:
        handles += [Line2D([], [], color="k", marker="o", ls="", ms=3.5, label="Monte Carlo, 99.9% interval"),
                    Line2D([], [], color="k", marker="v", ls="", ms=4, label="no hits: upper end of the interval")]
    ax.legend(handles=handles, fontsize=7, loc="lower right")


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
