"""
The pictures of a learned Pareto set: objective space, parameter space, learning curves.

Every point is coloured by its preference, the same way in every picture, so a front, its
t-SNE and the preference simplex can be read side by side: for two objectives by ω₁ on a
colour map, for three objectives ω itself as an RGB colour.  Figures are built with
matplotlib's object API (no pyplot state, no display needed) and saved as PNG and, where
asked, SVG.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import matplotlib
import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from hypermorl_ros.core.training_log import read_training_log
from hypermorl_ros.evaluation.metrics import pareto_front

COLOR_MAP = "viridis"


def preference_colors(preferences: np.ndarray) -> np.ndarray:
    """RGBA colours: ω₁ on the colour map for m = 2, ω as RGB for m = 3."""
    preferences = np.asarray(preferences, dtype=np.float64)
    if preferences.shape[1] == 2:
        return colormaps[COLOR_MAP](preferences[:, 0])
    rgb = np.clip(preferences[:, :3], 0.0, 1.0)
    return np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1)


def save(figure: Figure, path: str | Path, svg: bool = False) -> list[Path]:
    """Save as PNG (and SVG beside it); returns the files written."""
    path = Path(path).with_suffix(".png")
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120, bbox_inches="tight")
    written = [path]
    if svg:  # no date and fixed element ids: the same figure gives the same file
        with matplotlib.rc_context({"svg.hashsalt": "hypermorl_ros"}):
            figure.savefig(path.with_suffix(".svg"), bbox_inches="tight",
                           metadata={"Date": None})
        written.append(path.with_suffix(".svg"))
    return written


def _simplex_axes(figure: Figure, position, preferences: np.ndarray, colors: np.ndarray):
    """Draw the preference simplex with each evaluated ω in its colour."""
    m = preferences.shape[1]
    if m == 2:
        axes = figure.add_subplot(position)
        axes.scatter(preferences[:, 0], preferences[:, 1], c=colors, s=12)
        axes.set_xlabel("ω₁")
        axes.set_ylabel("ω₂")
    else:
        axes = figure.add_subplot(position)
        corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3) / 2]])
        xy = preferences[:, :3] @ corners
        axes.plot(*np.vstack([corners, corners[:1]]).T, color="0.6", linewidth=0.8)
        axes.scatter(xy[:, 0], xy[:, 1], c=colors, s=8)
        for corner, label in zip(corners, ("ω₁", "ω₂", "ω₃")):
            axes.annotate(label, corner, textcoords="offset points", xytext=(0, 4),
                          ha="center")
        axes.set_axis_off()
    axes.set_aspect("equal")
    axes.set_title("preferences")
    return axes


def _objective_axes(figure: Figure, position, m: int):
    return figure.add_subplot(position, projection="3d" if m == 3 else None)


def front_figure(results: dict, title: str | None = None) -> Figure:
    """Objectives of every evaluated preference (non-dominated ones ringed), simplex beside."""
    objectives = np.asarray(results["objectives"], dtype=np.float64)
    preferences = np.asarray(results["preferences"], dtype=np.float64)
    names = (results.get("objective_names")
             or [f"objective {i + 1}" for i in range(objectives.shape[1])])
    m = objectives.shape[1]
    colors = preference_colors(preferences)
    figure = Figure(figsize=(11, 4.8))
    grid = figure.add_gridspec(1, 2, width_ratios=(2.2, 1))
    axes = _objective_axes(figure, grid[0, 0], m)
    axes.scatter(*objectives.T, c=colors, s=14, **({"depthshade": False} if m == 3 else {}))
    front = pareto_front(objectives)
    front = front[(front >= 0).all(axis=1)]
    if m == 2 and len(front):
        order = np.argsort(front[:, 0])
        axes.plot(*front[order].T, color="0.3", linewidth=0.8, label="non-dominated")
        axes.legend(loc="lower left")
    axes.set_xlabel(names[0])
    axes.set_ylabel(names[1])
    if m == 3:
        axes.set_zlabel(names[2])
    summary = (f"HV {results['hv']:.4g}, {results.get('num_nondominated', len(front))} "
               f"non-dominated of {len(objectives)}")
    axes.set_title(f"{title or results.get('env_id', '')}\n{summary}")
    _simplex_axes(figure, grid[0, 1], preferences, colors)
    return figure


def tsne_embedding(thetas: np.ndarray, seed: int = 0, runs: int = 10) -> np.ndarray:
    """
    Embed the θ rows in 2-D by t-SNE, as the paper draws them (Appendix D.1).

    Perplexity 50 (or less for small sets), the best of ``runs`` runs by KL divergence.

    Parameters are standardised per coordinate first, so that large-magnitude weights (often
    the critic's) do not decide the picture alone.
    """
    from sklearn.manifold import TSNE

    thetas = np.asarray(thetas, dtype=np.float64)
    spread = thetas.std(axis=0)
    scaled = (thetas - thetas.mean(axis=0)) / np.where(spread > 0, spread, 1.0)
    perplexity = float(min(50.0, max(2.0, (len(thetas) - 1) / 3)))
    best = None
    for run in range(runs):
        tsne = TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=seed + run)
        embedding = tsne.fit_transform(scaled)
        if best is None or tsne.kl_divergence_ < best[0]:
            best = (tsne.kl_divergence_, embedding)
    return best[1]


def tsne_figure(thetas: np.ndarray, preferences: np.ndarray, title: str = "",
                seed: int = 0, runs: int = 10) -> Figure:
    """Draw the generated policies θ(ω) embedded in 2-D by t-SNE, coloured by preference."""
    thetas = np.asarray(thetas, dtype=np.float64)
    embedding = tsne_embedding(thetas, seed, runs)
    colors = preference_colors(preferences)
    figure = Figure(figsize=(10, 4.6))
    grid = figure.add_gridspec(1, 2, width_ratios=(1.6, 1))
    axes = figure.add_subplot(grid[0, 0])
    axes.scatter(embedding[:, 0], embedding[:, 1], c=colors, s=12)
    axes.set_xlabel("t-SNE 1")
    axes.set_ylabel("t-SNE 2")
    axes.set_title(f"{title}\nθ(ω) for {len(thetas)} preferences "
                   f"({thetas.shape[1]} parameters each)")
    _simplex_axes(figure, grid[0, 1], preferences, colors)
    return figure


def read_hv_curve(run: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, HV) of every evaluation in a run's ``log.csv``."""
    rows = [row for row in read_training_log(run) if row.get("hv")]
    if not rows:
        raise ValueError(f"{run}: no HV evaluations logged yet")
    return (np.array([int(row["env_steps"]) for row in rows]),
            np.array([float(row["hv"]) for row in rows]))


def learning_curve_figure(groups: dict[str, Sequence[str | Path]], title: str = "") -> Figure:
    """
    HV over env steps; each group (label -> runs) as its mean ± std over runs.

    Runs of one group are compared at the env-step counts they share; a group of one run is
    drawn as its own curve.
    """
    figure = Figure(figsize=(7, 4.5))
    axes = figure.add_subplot()
    for label, runs in groups.items():
        curves = [read_hv_curve(run) for run in runs]
        steps = sorted(set.intersection(*(set(s.tolist()) for s, _ in curves)))
        if not steps:
            raise ValueError(f"{label}: the runs share no evaluation step")
        values = np.array([[dict(zip(s.tolist(), h))[step] for step in steps]
                           for s, h in curves])
        mean, std = values.mean(axis=0), values.std(axis=0)
        line, = axes.plot(steps, mean, label=f"{label} (n={len(runs)})")
        if len(runs) > 1:
            axes.fill_between(steps, mean - std, mean + std, color=line.get_color(),
                              alpha=0.25)
    axes.set_xlabel("env steps")
    axes.set_ylabel("hypervolume")
    axes.set_title(title or "learning curves")
    axes.legend()
    axes.grid(alpha=0.3)
    return figure


def ablation_figure(study: str, values: Sequence[float], means: np.ndarray, stds: np.ndarray,
                    title: str) -> Figure:
    """Draw the final HV against the ablated setting, with the std over seeds as error bars."""
    figure = Figure(figsize=(6, 4))
    axes = figure.add_subplot()
    axes.errorbar([f"{v:g}" for v in values], means, yerr=stds, fmt="o-", capsize=4)
    axes.set_xlabel({"d": "reduced dimension d", "alpha": "warm-up fraction α"}[study])
    axes.set_ylabel("hypervolume")
    axes.set_title(title)
    axes.grid(alpha=0.3)
    return figure


def demo_figure(front: dict | None, preferences: np.ndarray, achieved: np.ndarray,
                predicted: np.ndarray, names: Iterable[str], title: str) -> Figure:
    """Draw the points a ROS run achieved over the model's evaluated front (3-D for m = 3)."""
    names = list(names)
    m = achieved.shape[1]
    colors = preference_colors(preferences)
    figure = Figure(figsize=(7, 5))
    axes = _objective_axes(figure, 111, m)
    flat = {"depthshade": False} if m == 3 else {}
    if front is not None:
        objectives = np.asarray(front["objectives"])
        axes.scatter(*objectives[:, :m].T, s=8, color="0.75",
                     label=f"evaluated front ({len(objectives)} preferences)", **flat)
    axes.scatter(*predicted.T, s=90, facecolors="none", edgecolors=colors,
                 linewidths=1.5, label="predicted by evaluation", **flat)
    axes.scatter(*achieved.T, s=60, marker="*", c=colors,
                 edgecolors="black", linewidths=0.5, label="achieved in the ROS loop", **flat)
    for preference, point in zip(preferences, achieved):
        text = "ω=(" + ", ".join(f"{w:.2f}" for w in preference) + ")"
        if m == 3:
            axes.text(*point, text, fontsize=7)
        else:
            axes.annotate(text, point, textcoords="offset points", xytext=(6, 4), fontsize=8)
    axes.set_xlabel(names[0])
    axes.set_ylabel(names[1])
    if m == 3:
        axes.set_zlabel(names[2])
    axes.set_title(title)
    axes.legend(loc="upper left" if m == 3 else "lower left", fontsize=8)
    axes.grid(alpha=0.3)
    return figure
