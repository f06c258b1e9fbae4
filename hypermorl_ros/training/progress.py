"""Progress of a training run on the terminal, for ``hypermorl-train`` and the ablation driver."""

from __future__ import annotations


class ProgressReporter:
    """A tqdm bar over env steps (stage, steps/s, ETA, last HV), or log lines with --quiet."""

    def __init__(self, quiet: bool):
        self.quiet, self.bar = quiet, None

    def start(self, trainer) -> None:
        if not self.quiet:
            from tqdm import tqdm
            self.bar = tqdm(total=trainer.planned_env_steps, initial=trainer.env_steps,
                            unit="step", unit_scale=True, dynamic_ncols=True,
                            desc=trainer.config.env_id)

    def __call__(self, row: dict) -> None:
        hv = row.get("last_hv")
        if self.bar is not None:
            self.bar.update(row["env_steps"] - self.bar.n)
            postfix = {"stage": row["stage"], "it": row["iteration"]}
            if row.get("steps_per_s"):
                postfix["steps/s"] = f"{row['steps_per_s']:.0f}"
            if hv is not None:
                postfix["HV"] = f"{hv:.4g}"
            self.bar.set_postfix(postfix, refresh=False)
        else:
            print(progress_line(row), flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def progress_line(row: dict, planned_steps: int | None = None) -> str:
    """One log row as ``psl 120 | 5898240 steps (49 %) | 3100 steps/s | HV 2.8e+04``."""
    steps = f"{row['env_steps']} steps"
    if planned_steps:
        steps += f" ({100 * row['env_steps'] / planned_steps:.0f} %)"
    fields = [f"{row['stage']} {row['iteration']}", steps]
    if row.get("steps_per_s"):
        fields.append(f"{row['steps_per_s']:.0f} steps/s")
    hv = row.get("hv") if row.get("hv") not in (None, "") else None
    if hv is not None:
        fields.append(f"HV {hv:.6g}")
    return " | ".join(fields)
