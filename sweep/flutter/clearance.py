"""Flutter clearance per loading, from the rows of flutter.parquet.

A loading is cleared only when it is cleared in every case and at every flight
condition it was solved for: no root's damping crosses zero below the
condition's clearance speed (docs/config.md, ``[flutter]``).  Its margin is the
smallest over those (case, condition) rows, (V_f / V_clearance - 1) x 100, and
its critical row the one with that margin (without clearance speeds: the lowest
flutter speed), which names the critical case, condition and mode.

With an ``[envelope]`` (:mod:`sweep.inputs.envelope`) whose criterion judges, the matched
rows (one per envelope altitude) are judged against it (:func:`boundary`): the **speed
margin** holds at an altitude when the matched flutter speed, in EAS, is at or above the
enlarged envelope's speed there (:meth:`sweep.inputs.envelope.Envelope.requirements`: the
margin on V_L at constant altitude and at constant Mach), or no root crosses in the range;
the **damping** holds when every critical root has a damping coefficient of at least the
criterion's ``damping_g`` at all speeds up to V_L (:mod:`sweep.flutter.mechanism`).  Their
margin is (V_f,EAS / V_req,EAS - 1) x 100, like a clearance speed's, so that the critical
row is the one of the smallest margin over fixed and matched rows alike.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["BOUNDARY_COLUMNS", "CLEARANCE_COLUMNS", "boundary", "clearance", "flutter_violations", "least_cleared"]

CLEARANCE_COLUMNS = [
    "config_id",
    "cleared",
    "failed_criteria",
    "margin_percent",
    "limit_margin_percent",
    "flutter_speed_m_s",
    "flutter_eas_m_s",
    "flutter_frequency_hz",
    "critical_case",
    "critical_condition",
    "governing_altitude_m",
    "governing_mach",
    "critical_mode",
    "critical_label",
    "crossing",
    "mechanism",
    "min_damping",
    "min_damping_mode",
    "min_damping_label",
    "min_damping_case",
    "min_damping_altitude_m",
    "critical_damping",
    "solved",
    "failed",
]

BOUNDARY_COLUMNS = [
    "config_id",
    "case",
    "altitude_m",
    "condition",
    "criterion",
    "damping_required",
    "limit_eas_m_s",
    "limit_mach",
    "required_eas_m_s",
    "governed_by",
    "flutter_speed_m_s",
    "flutter_eas_m_s",
    "flutter_mach",
    "flutter_frequency_hz",
    "matched",
    "mode",
    "label",
    "crossing",
    "mechanism",
    "margin_percent",
    "limit_margin_percent",
    "speed_cleared",
    "min_damping",
    "min_damping_mode",
    "min_damping_label",
    "critical_damping",
    "critical_damping_mode",
    "damping_cleared",
    "cleared",
    "status",
]


#: the prefix of an envelope altitude's matched condition (:func:`sweep.inputs.aerospec.matched_name`)
MATCHED = "matched ISA "


def _objects(s: pd.Series) -> np.ndarray:
    """A column's values as objects, None where missing (NaN, NA, None)."""
    return s.astype(object).where(s.notna(), None).to_numpy(dtype=object)


def _floats(s: pd.Series) -> np.ndarray:
    """A column's values as float64, NaN where missing."""
    return pd.to_numeric(s, errors="coerce").to_numpy(dtype=float, na_value=np.nan)


def _tristate(value: np.ndarray, known: np.ndarray) -> np.ndarray:
    """An object array of True/False where ``known``, None elsewhere."""
    out = np.full(len(value), None, dtype=object)
    out[known] = value[known]
    return out


def boundary(f: pd.DataFrame, envelope) -> pd.DataFrame:
    """The flutter boundary of every loading: one row per (loading, case, envelope
    altitude) from the matched rows of ``f`` (flutter.parquet) and the ``envelope``
    (module docstring).  ``margin_percent`` = (V_f,EAS / V_req,EAS - 1) x 100 (null without
    a crossing in the range), ``limit_margin_percent`` = (V_f,EAS / V_L,EAS - 1) x 100 (to
    compare with the criterion's margin, e.g. 15 %); ``speed_cleared``, ``damping_cleared``
    and ``cleared`` are null with criterion "none", for a failed row, and (damping) when the
    criterion has no damping requirement.  Column-wise over all rows of an altitude at once."""
    if envelope is None or f.empty or "altitude_m" not in f:
        return pd.DataFrame({c: pd.Series(dtype=object) for c in BOUNDARY_COLUMNS})
    from sweep.inputs.aerospec import matched_name

    reqs = envelope.requirements()
    cond = f["condition"].astype(str).to_numpy()
    judges = envelope.judges
    parts = []
    for p, req in zip(envelope.points, reqs):
        g = f[cond == matched_name(p.altitude_m)]
        if g.empty:
            continue
        ok = (g["status"] == "ok").to_numpy()
        ve = np.where(ok, _floats(g["flutter_eas_m_s"]), np.nan)  # V_f,EAS of the solved rows
        crossing = ~np.isnan(ve)
        with np.errstate(invalid="ignore"):
            speed_ok = ~crossing | (ve >= req.eas_m_s * (1 - 1e-12))
        sc = _tristate(speed_ok, ok & judges)
        dc = np.full(len(g), None, dtype=object)
        if judges and envelope.damping_g is not None:
            cd = _floats(g["critical_damping"])
            with np.errstate(invalid="ignore"):
                dc = _tristate(np.isnan(cd) | (cd >= envelope.damping_g), ok)
        cleared = _tristate(speed_ok & np.array([d is None or bool(d) for d in dc], dtype=bool), ok & judges)
        n = len(g)
        parts.append(
            pd.DataFrame(
                {
                    "config_id": g["config_id"].astype(str).to_numpy(dtype=object),
                    "case": g["case"].astype(str).to_numpy(dtype=object),
                    "altitude_m": np.full(n, p.altitude_m),
                    "condition": g["condition"].astype(str).to_numpy(dtype=object),
                    "criterion": envelope.criterion,
                    "damping_required": envelope.damping_g,
                    "limit_eas_m_s": p.limit_eas_m_s,
                    "limit_mach": p.limit_mach,
                    "required_eas_m_s": req.eas_m_s,
                    "governed_by": req.governed_by,
                    "flutter_speed_m_s": _floats(g["flutter_speed_m_s"]),
                    "flutter_eas_m_s": ve,
                    "flutter_mach": _floats(g["mach"]),
                    "flutter_frequency_hz": _floats(g["flutter_frequency_hz"]),
                    "matched": _objects(g["matched"]),
                    "mode": _objects(g["mode"]),
                    "label": _objects(g["label"]),
                    "crossing": _objects(g["crossing"]),
                    "mechanism": _objects(g["mechanism"]),
                    "margin_percent": (ve / req.eas_m_s - 1.0) * 100.0,
                    "limit_margin_percent": (ve / p.limit_eas_m_s - 1.0) * 100.0,
                    "speed_cleared": sc,
                    "min_damping": _floats(g["min_damping"]),
                    "min_damping_mode": _objects(g["min_damping_mode"]),
                    "min_damping_label": _objects(g["min_damping_label"]),
                    "critical_damping": _floats(g["critical_damping"]),
                    "critical_damping_mode": _objects(g["critical_damping_mode"]),
                    "damping_cleared": dc,
                    "cleared": cleared,
                    "status": g["status"].astype(str).to_numpy(dtype=object),
                },
                columns=BOUNDARY_COLUMNS,
            )
        )
    if not parts:
        return pd.DataFrame({c: pd.Series(dtype=object) for c in BOUNDARY_COLUMNS})
    out = pd.concat(parts, ignore_index=True)
    return out.sort_values(["config_id", "case", "altitude_m"], kind="stable").reset_index(drop=True)


def _judged(f: pd.DataFrame, bnd: pd.DataFrame | None) -> pd.DataFrame:
    """Every judged (loading, case, condition): the fixed conditions' rows of ``f`` with their
    clearance-speed verdict and margin, and the envelope's matched rows with the speed
    verdict and margin of :func:`boundary` (the damping verdict apart)."""
    base = f.assign(
        case=f["case"].astype(str),
        condition=f["condition"].astype(str),
        label=f["label"].astype(object),
        crossing=f["crossing"].astype(object),
    )
    for c, default in (
        ("flutter_eas_m_s", np.nan),
        ("altitude_m", np.nan),
        ("mechanism", None),
        ("mach", np.nan),
        ("matched", None),
    ):
        if c not in base:
            base[c] = default
    fixed = base[base["matched"].isna() & ~base["condition"].str.startswith(MATCHED)].copy()
    fixed["limit_margin_percent"] = np.nan
    fixed["speed_cleared"] = fixed["cleared"]
    fixed["governing_altitude_m"] = fixed["altitude_m"]
    parts = [fixed]
    if bnd is not None and not bnd.empty:
        m = bnd.rename(columns={"flutter_mach": "mach", "altitude_m": "governing_altitude_m"}).copy()
        parts.append(m)
    cols = [
        "config_id",
        "case",
        "condition",
        "margin_percent",
        "limit_margin_percent",
        "flutter_speed_m_s",
        "flutter_eas_m_s",
        "flutter_frequency_hz",
        "governing_altitude_m",
        "mach",
        "mode",
        "label",
        "crossing",
        "mechanism",
        "speed_cleared",
        "status",
    ]
    out = (
        pd.concat([p[cols] for p in parts if not p.empty], ignore_index=True)
        if any(not p.empty for p in parts)
        else pd.DataFrame(columns=cols)
    )
    return out


def least_cleared(f: pd.DataFrame, bnd: pd.DataFrame | None = None, n: int = 10) -> dict[str, pd.DataFrame]:
    """Per case of ``f`` (with ``bnd`` its :func:`boundary`), the ``n`` first loadings of the
    clearance order over that case's rows alone, among those with a crossing: what
    :func:`clearance` of the case's rows would list first, with the columns ``config_id``,
    ``critical_condition``, ``critical_mode``, ``flutter_speed_m_s``,
    ``flutter_frequency_hz`` and ``margin_percent`` of each one's critical row.  One sort of
    the judged rows by (loading, case, margin, flutter speed, condition) gives every
    (loading, case)'s critical row at once."""
    if f.empty:
        return {}
    j = _judged(f, bnd)
    order = j.sort_values(
        ["config_id", "case", "margin_percent", "flutter_speed_m_s", "condition"], na_position="last", kind="stable"
    )
    crit = order.groupby(["config_id", "case"], sort=False).head(1)
    crit = crit[crit["flutter_speed_m_s"].notna()]
    out = {}
    for case, g in crit.groupby("case", sort=True):
        top = g.sort_values(["margin_percent", "flutter_speed_m_s", "config_id"], na_position="last", kind="stable")
        top = top.head(n)
        out[str(case)] = pd.DataFrame(
            {
                "config_id": top["config_id"].astype(str).to_numpy(dtype=object),
                "critical_condition": top["condition"].astype(str).to_numpy(dtype=object),
                "critical_mode": pd.array([None if pd.isna(m) else int(m) for m in top["mode"]], "Int64"),
                "flutter_speed_m_s": top["flutter_speed_m_s"].to_numpy(dtype=float),
                "flutter_frequency_hz": _floats(top["flutter_frequency_hz"]),
                "margin_percent": _floats(top["margin_percent"]),
            }
        )
    return out


#: failed_criteria by its bits (speed margin 1, damping 2, clearance speed 4), named in that order
_FAILED = [
    ", ".join(name for bit, name in ((1, "speed margin"), (2, "damping"), (4, "clearance speed")) if k & bit) or None
    for k in range(8)
]


def clearance(f: pd.DataFrame, bnd: pd.DataFrame | None = None, envelope=None) -> pd.DataFrame:
    """One row per loading of ``f`` (flutter.parquet's columns), with ``bnd`` its
    :func:`boundary` against ``envelope``: ``cleared`` (True, False, or None when some judged
    row has no verdict and none fails), ``failed_criteria`` ("speed margin", "damping",
    "clearance speed", comma-separated; None when cleared or without a verdict),
    ``margin_percent`` (the smallest over the judged rows: (V_f / V_clearance - 1) x 100 at a
    fixed condition, (V_f,EAS / V_req,EAS - 1) x 100 at an envelope altitude; None when no
    judged row has a crossing in the speed range), ``limit_margin_percent`` (that row's margin
    over V_L in EAS, envelope rows), the critical row's flight condition, governing altitude
    and Mach number, flutter speed (TAS and EAS), mode, label, crossing kind and mechanism;
    the least damping of any elastic root up to V_L over the envelope rows with its mode,
    case and altitude, and the least damping of the critical roots; ``solved`` (rows of ``f``)
    and ``failed`` (rows whose status is not ok).  Sorted by margin, then flutter speed (most
    critical first), loadings without a crossing last.

    Group-wise over all loadings at once: every row is mapped to its loading's position, a
    per-loading "in any row" is a count over those positions, a per-loading "least" a sort."""
    if f.empty:
        return pd.DataFrame({c: pd.Series(dtype=object) for c in CLEARANCE_COLUMNS})
    j = _judged(f, bnd)
    order = j.sort_values(
        ["config_id", "margin_percent", "flutter_speed_m_s", "case", "condition"], na_position="last", kind="stable"
    )
    crit = order.groupby("config_id", sort=False).head(1).set_index("config_id")
    ids = pd.Index(crit.index)
    n = len(ids)

    def anywhere(where: np.ndarray, mask) -> np.ndarray:
        """Per loading: whether ``mask`` holds in any of its rows (``where``: their positions)."""
        m = np.asarray(mask, dtype=bool)
        return np.bincount(where[m], minlength=n) > 0

    pos = ids.get_indexer(j["config_id"])
    env = j["condition"].astype(str).str.startswith(MATCHED).to_numpy(dtype=bool)
    sc = j["speed_cleared"]
    sc_false = sc.eq(False).to_numpy(dtype=bool)
    speed_bad = anywhere(pos, env & sc_false)
    fixed_bad = anywhere(pos, ~env & sc_false)
    unknown = anywhere(pos, sc.isna().to_numpy(dtype=bool))
    damping = None if envelope is None or not envelope.judges else envelope.damping_g
    damping_bad = np.zeros(n, dtype=bool)
    md, md_alt, cdmin = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    md_mode, md_label, md_case = (np.full(n, None, dtype=object) for _ in range(3))
    if bnd is not None and not bnd.empty:
        bpos = ids.get_indexer(bnd["config_id"])
        inb = bpos >= 0
        dcl = bnd["damping_cleared"]
        if damping is not None:
            damping_bad = anywhere(bpos, inb & dcl.eq(False).to_numpy(dtype=bool))
            unknown |= anywhere(bpos, inb & dcl.isna().to_numpy(dtype=bool))
        # the least-damped root over the loading's boundary rows: the first row of the least
        # min_damping in boundary order (by loading, case, altitude), as idxmin picks it
        mdv = _floats(bnd["min_damping"])
        rows = np.flatnonzero(inb & ~np.isnan(mdv))
        if len(rows):
            k = rows[np.lexsort((rows, mdv[rows], bpos[rows]))]
            k = k[np.r_[True, bpos[k][1:] != bpos[k][:-1]]]
            at = bpos[k]
            md[at] = mdv[k]
            md_mode[at] = _objects(bnd["min_damping_mode"])[k]
            md_label[at] = [x if isinstance(x, str) else None for x in _objects(bnd["min_damping_label"])[k]]
            md_case[at] = _objects(bnd["case"])[k]
            md_alt[at] = _floats(bnd["altitude_m"])[k]
            # the least critical damping over the same rows, of the loadings that have a least damping
            cdv = _floats(bnd["critical_damping"])
            least = np.full(n, np.inf)
            ok = inb & ~np.isnan(cdv)
            np.minimum.at(least, bpos[ok], cdv[ok])
            found = np.zeros(n, dtype=bool)
            found[at] = True
            cdmin = np.where(found & np.isfinite(least), least, np.nan)
    bits = speed_bad.astype(np.int64) + 2 * (damping_bad & (damping is not None)) + 4 * fixed_bad
    verdict = np.full(n, True, dtype=object)
    verdict[unknown] = None
    verdict[bits > 0] = False
    fpos = ids.get_indexer(f["config_id"])
    fin = fpos >= 0
    failed_rows = (f["status"] != "ok").to_numpy(dtype=bool)
    has = crit["flutter_speed_m_s"].notna()
    out = pd.DataFrame(
        {
            "config_id": ids.astype(str),
            "cleared": verdict,
            "failed_criteria": np.array(_FAILED, dtype=object)[bits],
            "margin_percent": crit["margin_percent"].to_numpy(dtype=float),
            "limit_margin_percent": crit["limit_margin_percent"].to_numpy(dtype=float),
            "flutter_speed_m_s": crit["flutter_speed_m_s"].to_numpy(dtype=float),
            "flutter_eas_m_s": crit["flutter_eas_m_s"].to_numpy(dtype=float),
            "flutter_frequency_hz": crit["flutter_frequency_hz"].to_numpy(dtype=float),
            "critical_case": np.where(has, crit["case"], None),
            "critical_condition": np.where(has, crit["condition"], None),
            "governing_altitude_m": np.where(has, crit["governing_altitude_m"].astype(float), np.nan),
            "governing_mach": np.where(has, crit["mach"].astype(float), np.nan),
            "critical_mode": crit["mode"].astype("Int64").to_numpy(),
            "critical_label": crit["label"].to_numpy(dtype=object),
            "crossing": crit["crossing"].to_numpy(dtype=object),
            "mechanism": crit["mechanism"].to_numpy(dtype=object),
            "min_damping": md,
            "min_damping_mode": pd.array([None if m is None or pd.isna(m) else int(m) for m in md_mode], "Int64"),
            "min_damping_label": md_label,
            "min_damping_case": md_case,
            "min_damping_altitude_m": md_alt,
            "critical_damping": cdmin,
            "solved": np.bincount(fpos[fin], minlength=n),
            "failed": np.bincount(fpos[fin & failed_rows], minlength=n),
        }
    )
    out = out.sort_values(["margin_percent", "flutter_speed_m_s", "config_id"], na_position="last", kind="stable")
    return out.reset_index(drop=True)[CLEARANCE_COLUMNS]


def flutter_violations(
    f: pd.DataFrame, check: str = "flutter clearance", bnd: pd.DataFrame | None = None
) -> pd.DataFrame:
    """The failing rows in the columns of violations.parquet
    (:data:`sweep.modes.placement.VIOLATION_COLUMNS`), worst first:

    - each (loading, case, fixed condition) of flutter.parquet not cleared by its clearance
      speed: check "<check> (<condition>)", type "flutter", label the mode that goes
      unstable, frequency_hz its flutter frequency, value the flutter speed, limit the
      clearance speed, margin value - limit, unit m/s;
    - with ``bnd`` (:func:`boundary`, boundary.parquet), one row per (loading, case,
      criterion) that fails: "<criterion> speed margin" (type "flutter", at the altitude of
      the smallest margin: value its flutter EAS, limit the enlarged envelope's EAS, unit
      "m/s EAS", label the mechanism) and "<criterion> damping" (type "damping": value the
      least damping coefficient of the critical roots up to V_L, limit the required one,
      unit "1")."""
    bad = f[f["cleared"].eq(False)]
    if "condition" in bad:
        bad = bad[~bad["condition"].astype(str).str.startswith(MATCHED)]
    limit = bad["flutter_speed_m_s"] / (1.0 + bad["margin_percent"] / 100.0)
    out = pd.DataFrame(
        {
            "check": [f"{check} ({c})" for c in bad["condition"].astype(str)],
            "type": "flutter",
            "case": bad["case"].astype(str).to_numpy(),
            "config_id": bad["config_id"].astype(str).to_numpy(),
            "label": [str(x) if isinstance(x, str) else f"mode {int(m)}" for x, m in zip(bad["label"], bad["mode"])],
            "reference_label": None,
            "frequency_hz": bad["flutter_frequency_hz"].to_numpy(dtype=float),
            "reference_frequency_hz": np.nan,
            "value": bad["flutter_speed_m_s"].to_numpy(dtype=float),
            "limit": limit.to_numpy(dtype=float),
            "margin": (bad["flutter_speed_m_s"] - limit).to_numpy(dtype=float),
            "unit": "m/s",
        }
    )
    extra = []
    if bnd is not None and not bnd.empty:
        crit = str(bnd["criterion"].iloc[0])
        name = crit.upper() if crit.startswith("mil") else "14 CFR 25.629"
        req = bnd["damping_required"].iloc[0]
        extra.append(_envelope_speed_violations(bnd, name))
        if pd.notna(req):
            extra.append(_envelope_damping_violations(bnd, name, float(req)))
    extra = [e for e in extra if len(e)]
    if extra:
        out = pd.concat([out, *[e[out.columns] for e in extra]], ignore_index=True)
    return out.sort_values(["margin", "config_id", "case", "check"], kind="stable").reset_index(drop=True)


def _first_least(b: pd.DataFrame, mask: np.ndarray, column: str) -> pd.DataFrame:
    """Per (loading, case) of the boundary rows ``b`` where ``mask`` holds: the first row
    (in ``b``'s order) of the least ``column``, as ``idxmin`` picks it."""
    rows = b[mask]
    if rows.empty:
        return rows
    key = rows.assign(_case=rows["case"].astype(str).to_numpy(), _v=_floats(rows[column]), _o=np.arange(len(rows)))
    key = key.sort_values(["config_id", "_case", "_v", "_o"], kind="stable")
    return key.groupby(["config_id", "_case"], sort=False).head(1)


def _envelope_speed_violations(bnd: pd.DataFrame, name: str) -> pd.DataFrame:
    """One row per (loading, case) whose speed margin fails at some envelope altitude: that
    of the smallest margin (flutter_violations)."""
    r = _first_least(bnd, bnd["speed_cleared"].eq(False).to_numpy(dtype=bool), "margin_percent")
    mech, lab, mode = _objects(r["mechanism"]), _objects(r["label"]), _objects(r["mode"])
    eas, req = _floats(r["flutter_eas_m_s"]), _floats(r["required_eas_m_s"])
    return pd.DataFrame(
        {
            "check": [f"{name} speed margin ({c})" for c in r["condition"].astype(str)],
            "type": "flutter",
            "case": r["_case"].to_numpy(dtype=object) if len(r) else [],
            "config_id": r["config_id"].astype(str).to_numpy(dtype=object),
            "label": [
                x if isinstance(x, str) else (y if isinstance(y, str) else f"mode {int(m)}")
                for x, y, m in zip(mech, lab, mode)
            ],
            "reference_label": None,
            "frequency_hz": _floats(r["flutter_frequency_hz"]),
            "reference_frequency_hz": np.nan,
            "value": eas,
            "limit": req,
            "margin": eas - req,
            "unit": "m/s EAS",
        }
    )


def _envelope_damping_violations(bnd: pd.DataFrame, name: str, required: float) -> pd.DataFrame:
    """One row per (loading, case) whose damping fails at some envelope altitude: that of
    the least critical damping (flutter_violations)."""
    r = _first_least(bnd, bnd["damping_cleared"].eq(False).to_numpy(dtype=bool), "critical_damping")
    cd = _floats(r["critical_damping"])
    return pd.DataFrame(
        {
            "check": [f"{name} damping ({c})" for c in r["condition"].astype(str)],
            "type": "damping",
            "case": r["_case"].to_numpy(dtype=object) if len(r) else [],
            "config_id": r["config_id"].astype(str).to_numpy(dtype=object),
            "label": [None if m is None else f"mode {int(m)}" for m in _objects(r["critical_damping_mode"])],
            "reference_label": None,
            "frequency_hz": np.nan,
            "reference_frequency_hz": np.nan,
            "value": cd,
            "limit": required,
            "margin": cd - required,
            "unit": "1",
        }
    )
