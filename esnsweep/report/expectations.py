"""A study's checkable expectations of the papers, as the report lists them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

# Diverged networks' metrics stand at this value in statistics over log10 of a metric.
SENTINEL = 1e30


@dataclass(frozen=True)
class Expectation:
    """One expectation (SCIENCE.md's id and wording), what the data show, and the verdict."""

    id: str
    text: str
    measured: str
    reproduced: bool | None  # None: the table cannot answer it (``measured`` says why)


RESULT = {True: "reproduced", False: "not reproduced", None: "not answerable"}


def table(expectations: list[Expectation]) -> pd.DataFrame:
    return pd.DataFrame([{"id": e.id, "expectation": e.text, "measured": e.measured,
                          "result": RESULT[e.reproduced]}
                         for e in expectations])


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return centre - half, centre + half
