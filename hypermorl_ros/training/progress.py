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
            fields = [f"{row['stage']} {row['iteration']}", f"{row['env_steps']} steps"]
            if row.get("steps_per_s"):
                fields.append(f"{row['steps_per_s']:.0f} steps/s")
            if row.get("hv") not in (None, ""):
                fields.append(f"HV {row['hv']:.6g}")
            print(" | ".join(fields), flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
