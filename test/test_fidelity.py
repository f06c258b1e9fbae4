"""
The authors' pretrained hypernets score on this project's envs as they did on the original.

Expected (spec §8.2): HV 1-5 % below the stored ``hv=`` because contact dynamics differ between
MuJoCo 2.0 and current MuJoCo; a faithful port lands at about -1.2 % (Swimmer) and -4.2 %
(Walker2d).  The first preference's objectives match within 2 % (measured here: Swimmer +1.3 %
on speed and -0.1 % on energy, Walker2d +0.1 % and 0.0 %); later ones drift further (Swimmer's
third is +4 % on speed) as small physics differences compound over 500 closed-loop steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from hypermorl_ros.core.preferences import evaluation_preferences
from hypermorl_ros.evaluation.metrics import hypervolume
from hypermorl_ros.evaluation.evaluate import evaluate_thetas
from hypermorl_ros.evaluation.importer import import_reference
from reference_data import reference_path


def _stored(folder) -> tuple[float, np.ndarray]:
    lines = (folder / "objs.txt").read_text().splitlines()
    hv = float(lines[0].split("=")[1])
    objectives = np.array([[float(x) for x in line.split(",")] for line in lines[2:] if line])
    return hv, objectives


@pytest.mark.parametrize("env_id", ["MO-Swimmer-v2", "MO-Walker2d-v2"])
@pytest.mark.slow
def test_reference_checkpoint_fidelity(env_id: str) -> None:
    folder = reference_path("upstream-checkpoints", env_id)
    stored_hv, stored = _stored(folder)
    model = import_reference(folder)
    prefs = evaluation_preferences(2)
    assert len(stored) == len(prefs)
    result = evaluate_thetas(env_id, model.layout, model.generate(prefs),
                             model.obs_mean, model.obs_var)
    hv = hypervolume(result.objectives)
    print(f"{env_id}: HV {hv:.6g} vs stored {stored_hv:.6g} ({hv / stored_hv - 1:+.2%})")
    assert abs(hv / stored_hv - 1) < 0.05
    np.testing.assert_allclose(result.objectives[0], stored[0], rtol=0.02)
