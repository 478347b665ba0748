"""The other learners of the navigation study in the same closed loop as the ESNs
(:mod:`.online`): the scripted teacher (calibration: what the demonstrations do), the
one-hidden-layer perceptron and MPL-approx, trained off-line (:mod:`.offline`) on
demonstration log 2 of the camera setup."""

from __future__ import annotations

import jax
import numpy as np
import pandas as pd

from esnsweep.studies.navigation import offline
from esnsweep.studies.navigation.online import (evaluate, mpl_controller, perceptron_controller,
                                                teacher_controller, tries_table, try_keys)
from esnsweep.studies.navigation.robot import CLEAN, Robot


def baselines(count: int, tries: int, repeats: int, seed: int,
              robot: Robot = CLEAN) -> pd.DataFrame:
    """The other learners of Fig. 5 in the same closed loop (imperfections ``robot``),
    ``count`` controllers each, trained on log 2 (IMG setup): the scripted teacher
    (calibration), the perceptron and MPL-approx. The long table (``tries_table``)."""
    train, test = offline.log_split("img", 2)
    learners = {
        "teacher": (lambda m: teacher_controller(len(m)), list(range(count))),
        "perceptron": (perceptron_controller, [
            offline.perceptron(jax.random.PRNGKey(2000 + i), train, test,
                                  return_params=True)[2] for i in range(count)]),
        "mpl-approx": (mpl_controller, [
            offline.mpl_approx(np.random.default_rng([2, i]), train, test,
                                  return_rules=True)[2] for i in range(count)]),
    }
    frames = []
    for m, (method, (make, members)) in enumerate(learners.items()):
        keys = try_keys(seed + 1 + m, np.arange(count))
        o, t, r = evaluate(make, members, keys, tries, repeats, robot)
        frames.append(tries_table(method, o, t, r))
    return pd.concat(frames, ignore_index=True)
