"""Frequency-placement checks: the config's ``[[checks]]``, judged on every loading.

One class per check type; each knows the labels it needs, states its criterion in
words, and judges the labelled rows of one case.  A loading in which a mode the check
needs carries no identified label is not judged (it is counted as such).

    ratio_band     f(numerator) / f(denominator) must lie in [min, max]
    separation     every store mode whose name contains ``modes`` ("pitch") must be at
                   least ``min_percent`` % away from the mode labelled ``reference``
    min_frequency  the mode labelled ``label`` must be at least ``min_hz``
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["keyed", "Check", "RatioBand", "Separation", "MinFrequency", "VIOLATION_COLUMNS", "CHECK_TYPES"]

VIOLATION_COLUMNS = [
    "check",
    "type",
    "case",
    "config_id",
    "label",
    "reference_label",
    "frequency_hz",
    "reference_frequency_hz",
    "value",
    "limit",
    "margin",
    "unit",
]


@dataclass(frozen=True)
class Check:
    """What every check has: its name and the cases it applies to (None: all)."""

    name: str
    cases: tuple[str, ...] | None

    type = ""
    unit = ""

    def applies(self, case: str) -> bool:
        return self.cases is None or case in self.cases

    def labels(self) -> tuple[str, ...]:
        """The aircraft-mode labels the check names."""
        return ()

    def criterion(self) -> str:
        raise NotImplementedError

    def judge(self, rows: _Rows) -> tuple[pd.DataFrame, int]:
        """(violations with columns f, fr, label, reference_label, value, limit, margin,
        indexed by configuration key; number of loadings judged)."""
        raise NotImplementedError

    def evaluate(self, case: str, long: pd.DataFrame, rows: _Rows | None = None) -> tuple[pd.DataFrame, dict]:
        """Judge the labelled rows ``long`` (config_id, label, label_kind,
        label_station, label_store, frequency_hz) of one case.  Returns the
        violations (VIOLATION_COLUMNS, worst first) and the counts (judged,
        violations, loadings violating, worst margin).  ``rows``: ``long`` keyed
        (:func:`keyed`), when the caller judges several checks on the same rows."""
        rows = _Rows(long) if rows is None else rows
        j, judged = self.judge(rows)
        v = j[j["margin"] < 0]
        v = v.assign(
            config_id=np.asarray(rows.names[v.index.to_numpy()], dtype=object),
            check=self.name,
            type=self.type,
            case=case,
            unit=self.unit,
        )
        v = v.rename(columns={"f": "frequency_hz", "fr": "reference_frequency_hz"})[VIOLATION_COLUMNS]
        v = v.sort_values(["margin", "config_id"], kind="stable").reset_index(drop=True)
        stats = {
            "check": self.name,
            "case": case,
            "judged": judged,
            "violations": len(v),
            "loadings": v["config_id"].nunique(),
            "worst": float(v["margin"].min()) if len(v) else None,
        }
        return v, stats


def keyed(long: pd.DataFrame) -> _Rows:
    """The labelled rows ``long`` of one case keyed for :meth:`Check.evaluate` (built once
    for all the checks of a case)."""
    return _Rows(long)


def _text(s: pd.Series) -> np.ndarray:
    """A column's values as str objects, missing ones as "nan" (``astype(str)``'s), taken
    from the categories of a categorical column (one conversion per category, not per row)."""
    if isinstance(s.dtype, pd.CategoricalDtype):
        cats = np.append(np.asarray(s.cat.categories.astype(str), dtype=object), "nan")
        return cats[s.cat.codes.to_numpy()]  # code -1 (missing): the last, "nan"
    return s.astype(str).to_numpy(dtype=object)


class _Rows:
    """The labelled rows of one case, keyed by configuration for fast joins."""

    def __init__(self, long: pd.DataFrame):
        ids = long["config_id"].astype("category")
        self.key = ids.cat.codes.to_numpy()
        self.names = ids.cat.categories
        self.label = _text(long["label"])
        self.hz = long["frequency_hz"].to_numpy()
        self.store_mode = _store_mode_names(long)

    def freq(self, label: str) -> pd.Series:
        m = self.label == label
        return pd.Series(self.hz[m], index=self.key[m])


def _store_mode_names(long: pd.DataFrame) -> np.ndarray:
    """The store's own mode name ("pitch", "yaw 2") of each store-mode row, "" else:
    the label is "<station> <store> <mode>" and the station and store are columns."""
    out = np.full(len(long), "", dtype=object)
    if "label_kind" not in long:
        return out
    m = _text(long["label_kind"]) == "store"
    if m.any():
        lab = _text(long["label"])[m]
        st = _text(long["label_station"])[m]
        sto = _text(long["label_store"])[m]
        out[m] = [s[len(a) + len(b) + 2 :] for s, a, b in zip(lab, st, sto)]
    return out


@dataclass(frozen=True)
class RatioBand(Check):
    numerator: str = ""
    denominator: str = ""
    min: float = 0.0
    max: float = float("inf")

    type = "ratio_band"
    unit = "1"

    def labels(self) -> tuple[str, ...]:
        return (self.numerator, self.denominator)

    def criterion(self) -> str:
        r = f"f({self.numerator}) / f({self.denominator})"
        return f"{r} ≥ {self.min}" if np.isinf(self.max) else f"{self.min} ≤ {r} ≤ {self.max}"

    def judge(self, rows: _Rows) -> tuple[pd.DataFrame, int]:
        j = pd.concat(
            [rows.freq(self.numerator).rename("f"), rows.freq(self.denominator).rename("fr")], axis=1, join="inner"
        )
        j["label"], j["reference_label"] = self.numerator, self.denominator
        j["value"] = j["f"] / j["fr"]
        j["limit"] = np.where(j["value"] < self.min, self.min, self.max)
        j["margin"] = np.minimum(j["value"] - self.min, self.max - j["value"])
        return j, len(j)


@dataclass(frozen=True)
class Separation(Check):
    modes: str = ""
    reference: str = ""
    min_percent: float = 0.0

    type = "separation"
    unit = "%"

    def labels(self) -> tuple[str, ...]:
        return (self.reference,)

    def criterion(self) -> str:
        return f"every store mode named '…{self.modes}…' at least {self.min_percent} % away from {self.reference}"

    def judge(self, rows: _Rows) -> tuple[pd.DataFrame, int]:
        ref = rows.freq(self.reference).rename("fr")
        m = np.array([self.modes in s for s in rows.store_mode], dtype=bool)
        j = pd.DataFrame({"label": rows.label[m].astype(object), "f": rows.hz[m]}, index=rows.key[m]).join(
            ref, how="inner"
        )
        j["reference_label"] = self.reference
        j["value"] = (j["f"] - j["fr"]).abs() / j["fr"] * 100.0
        j["limit"] = self.min_percent
        j["margin"] = j["value"] - self.min_percent
        return j, len(ref)


@dataclass(frozen=True)
class MinFrequency(Check):
    label: str = ""
    min_hz: float = 0.0

    type = "min_frequency"
    unit = "Hz"

    def labels(self) -> tuple[str, ...]:
        return (self.label,)

    def criterion(self) -> str:
        return f"f({self.label}) ≥ {self.min_hz} Hz"

    def judge(self, rows: _Rows) -> tuple[pd.DataFrame, int]:
        j = rows.freq(self.label).rename("f").to_frame()
        j["label"], j["reference_label"], j["fr"] = self.label, None, np.nan
        j["value"] = j["f"]
        j["limit"] = self.min_hz
        j["margin"] = j["f"] - self.min_hz
        return j, len(j)


#: check type -> class, for the config parser
CHECK_TYPES: dict[str, type[Check]] = {c.type: c for c in (RatioBand, Separation, MinFrequency)}
