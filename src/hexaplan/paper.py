"""The paper's published results (Table III), for comparison with hexaplan's fronts."""

import numpy as np

__all__ = ["TABLE_III", "dominating_members"]

TABLE_III = np.array([
    [13.2290, 590.9442, 80.2547],
    [41.8716, 534.9809, 0.4507],
    [58.1619, 627.8426, 0.0710],
    [32.8239, 539.8275, 0.8165],
    [20.4133, 560.6964, 2.3507],
    [17.7856, 559.5589, 5.1738],
    [18.2296, 546.5203, 7.4551],
    [17.1669, 543.2831, 27.6839],
    [16.7738, 550.7996, 56.2927],
    [13.9860, 587.5719, 72.6191],
])
"""Table III: time (s), energy (J), max |actuator jerk| (mm/s^3) of the paper's ten Pareto
solutions. Its energies depend on mass properties the paper does not give (SPEC)."""


def dominating_members(front_out: np.ndarray, table: np.ndarray = TABLE_III) -> list[int | None]:
    """For each row of ``table``, the index of a front member (interface units) that matches or
    beats it on both time and jerk (the one of least energy among them), or None."""
    out: list[int | None] = []
    for t, _, j in table:
        ok = np.flatnonzero((front_out[:, 0] <= t) & (front_out[:, 2] <= j))
        out.append(int(ok[np.argmin(front_out[ok, 1])]) if len(ok) else None)
    return out
