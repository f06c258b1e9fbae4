"""
The paper's two ablations (§5.1, §5.2): the hypernet's reduced dimension d, and the warm-up α.

    hypermorl-ablation --study d --problem MO-Swimmer-v2 --total-steps 2000000 --out runs/abl-d
                       [--values 1 2 3 5 10 20] [--seed 470241 ...] [--prefs N]

Each (value, seed) is an ordinary training run with the problem's paper config, the budget
given and one setting changed, in ``OUT/<study>=<value>/seed=<seed>``.  Finished runs are kept
and interrupted ones resumed, so the driver can be stopped and started again.  At the end it
prints (and writes to ``OUT/ablation.md``, ``OUT/ablation.png``) the final HV per value as mean
± std over seeds, and the percentage against the reference value: the hypervolume improvement
percentage HVIP = (HV_α − HV_α=0) / HV_α=0 · 100 of the paper for α, and the change against
the default d = 10 for d.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


STUDIES = {
    # study -> (config field, values in the paper, reference value of the percentage)
    "d": ("hypernet_dim", [1, 2, 3, 5, 10, 20], 10),
    "alpha": ("warmup_fraction", [0.0, 0.05, 0.1, 0.15, 0.2], 0.0),
}


def run_folder(out: Path, study: str, value: float, seed: int) -> Path:
    return out / f"{study}={value:g}" / f"seed={seed}"


def train_one(config, folder: Path, quiet: bool) -> float:
    """Train (or resume, or just read) one run; returns its final HV."""
    from hypermorl_ros.analysis.plots import read_hv_curve
    from hypermorl_ros.core.model_file import model_file_path
    from hypermorl_ros.training.progress import ProgressReporter
    from hypermorl_ros.training.trainer import Trainer

    if not model_file_path(folder).is_file():
        resume = (folder / "checkpoint.pt").is_file()
        if not resume:  # killed before its first checkpoint: start that run over
            (folder / "log.csv").unlink(missing_ok=True)
        progress = ProgressReporter(quiet=quiet)
        trainer = Trainer(config, folder, resume=resume, on_iteration=progress)
        progress.start(trainer)
        try:
            trainer.run()
        finally:
            progress.close()
    return float(read_hv_curve(folder)[1][-1])


def summarize(study: str, hv: dict[float, list[float]]
              ) -> tuple[str, list[float], np.ndarray, np.ndarray]:
    """Return the Markdown table, and (values, means, stds) for the picture."""
    reference = STUDIES[study][2]
    values = sorted(hv)
    means = np.array([np.mean(hv[v]) for v in values])
    stds = np.array([np.std(hv[v]) for v in values])
    base = np.mean(hv[reference]) if reference in hv else None
    label = "HVIP vs α = 0" if study == "alpha" else "vs d = 10"
    lines = [f"| {study} | runs | HV mean ± std | {label} |", "|---|---|---|---|"]
    for value, mean, std in zip(values, means, stds):
        change = f"{100 * (mean - base) / base:+.1f} %" if base else ""
        lines.append(f"| {value:g} | {len(hv[value])} | {mean:.4g} ± {std:.3g} | {change} |")
    return "\n".join(lines), values, means, stds
