"""Coupled modes against the direct solution for one loading (Eqs. 24, 25).

The coupled modes are recovered to the output translations (Eqs. 9, 12, 16),
the direct modes are evaluated on the same rows, modes are paired by MAC, and
both sets are normalised to unit maximum displacement before generalized
masses are compared.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .coupling import Coupler
from .direct import (
    assemble_direct,
    direct_modes,
    frequency_error_percent,
    generalized_mass_error_percent,
    pair_modes,
    unit_max_generalized_mass,
)
from .entities import Station, StoreModel
from .fem.model import FEModel

__all__ = ["Comparison", "compare_with_direct"]


@dataclass(frozen=True)
class Comparison:
    """Per coupled mode (rigid-body modes first), arrays of length k.

    frequency_hz / direct_frequency_hz : Hz
    frequency_error_percent : Eq. 24
    generalized_mass / direct_generalized_mass : kg at unit maximum displacement
    generalized_mass_error_percent : Eq. 25 (NaN for rigid-body modes, whose
        shapes are any basis of a degenerate subspace)
    mac : MAC between the paired shapes on the output translations
    direct_index : which direct mode each coupled mode was paired with
    """

    frequency_hz: np.ndarray
    direct_frequency_hz: np.ndarray
    frequency_error_percent: np.ndarray
    generalized_mass: np.ndarray
    direct_generalized_mass: np.ndarray
    generalized_mass_error_percent: np.ndarray
    mac: np.ndarray
    direct_index: np.ndarray
    n_rigid: int

    def worst_frequency_error(self) -> float:
        return float(np.nanmax(np.abs(self.frequency_error_percent)))

    def worst_mass_error(self) -> float:
        return float(np.nanmax(np.abs(self.generalized_mass_error_percent)))


def compare_with_direct(
    coupler: Coupler,
    model: FEModel,
    stations: list[Station],
    store_models: dict[str, StoreModel],
    loading: dict[str, str | None],
    n_compare: int,
    *,
    extra_direct: int = 8,
) -> Comparison:
    """Solve ``loading`` both ways and compare its lowest ``n_compare`` modes.

    The direct solution computes ``n_compare + extra_direct`` modes so that a
    coupled mode can pair with a direct mode just above the compared range.
    """
    sol = coupler.solve(loading)
    uA, us = coupler.recover_output(sol)
    rows = [uA] + [us[s.name] for s in stations if s.name in us]
    cu = np.vstack(rows)[:, :n_compare]
    names = {st: nm for st, nm in loading.items() if nm not in (None, "empty")}
    direct = assemble_direct(model, list(stations), {st: store_models[nm] for st, nm in names.items()}, coupler.modes.output_dofs)
    dm = direct_modes(direct, n_compare + extra_direct)
    wc = sol.omega[:n_compare]
    pair, mac = pair_modes(cu, dm.output, wc, dm.omega)
    wd = dm.omega[pair]
    gmc = unit_max_generalized_mass(cu)
    gmd = unit_max_generalized_mass(dm.output[:, pair])
    em = generalized_mass_error_percent(gmc, gmd)
    rigid = wc == 0
    em = np.where(rigid, np.nan, em)
    return Comparison(
        frequency_hz=wc / (2 * np.pi),
        direct_frequency_hz=wd / (2 * np.pi),
        frequency_error_percent=frequency_error_percent(wc, wd),
        generalized_mass=gmc,
        direct_generalized_mass=gmd,
        generalized_mass_error_percent=em,
        mac=mac,
        direct_index=pair,
        n_rigid=int(rigid.sum()),
    )
