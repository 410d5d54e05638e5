"""The column-wise judge (issue 27) against a plain per-loading evaluation of the criteria.

The reference below is written from the criteria as docs/results.md states them
(clearance.parquet, boundary.parquet, violations.parquet), one loading at a time in plain
Python, without the code under test: a fixed condition's row is cleared as flutter.parquet
says; at an envelope altitude the speed margin holds when no root crosses or the matched
flutter EAS reaches the enlarged envelope's EAS, and the damping holds when the critical
roots keep at least ``damping_g``; a loading is cleared only when every row is, has no
verdict when a row has none and none fails; its critical row is the one of the smallest
margin (else the lowest flutter speed).  The enlarged envelope's speeds themselves come
from :meth:`sweep.inputs.envelope.Envelope.requirements` (tested in test_flutter_matched).

The synthetic flutter table has the edge cases: a loading without any crossing; a crossing
below V_L; a damping of 0.01 inside the envelope with no crossing; a fixed condition not
cleared; several conditions and altitudes with the critical row at different ones; a
loading with a failed (all-NaN) row.  The same table is judged as one file and as a
partitioned folder of two batches (the streaming path), which must give the same verdicts.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pyarrow as pa
import pytest

from sweep.flutter.clearance import boundary, clearance, flutter_violations
from sweep.inputs.aerospec import matched_name
from sweep.inputs.envelope import Envelope, _point
from sweep.io.dataset import DatasetWriter
from sweep.io.results import write_table
from sweep.modes.placement import MinFrequency, RatioBand
from sweep.runner.judge import judge_stage

CASES = ("symmetric", "antisymmetric")
FIXED = "M0.8 sea level"
V_CLEAR = 200.0  # m/s, the fixed condition's clearance speed
ALTS = (0.0, 3000.0)
ENV = Envelope("mil-a-8870c", tuple(_point(h, 230.0, 0.78) for h in ALTS), 1.15, 0.03)
SQRT_SIGMA = {h: p.sigma_root for h, p in zip(ALTS, ENV.points)}


def row(cid, case, cond, *, v=None, cd=None, md=None, md_mode=None, status="ok", mode=3, label=None):
    """One flutter.parquet row: ``v`` the flutter speed (TAS, None: no crossing), ``cd`` the
    critical damping, ``md`` the least damping (envelope rows)."""
    env = cond.startswith("matched")
    h = float(cond.split()[2]) if env else 0.0
    ok = status == "ok"
    eas = None if v is None or not ok else v * SQRT_SIGMA.get(h, 1.0)
    cleared = margin = None
    if not env and ok:
        cleared = v is None or v >= V_CLEAR
        margin = None if v is None else (v / V_CLEAR - 1.0) * 100.0
    return {
        "config_id": cid,
        "case": case,
        "condition": cond,
        "mach": (None if v is None else v / 340.0) if env else 0.8,
        "altitude_m": h,
        "matched": (None if v is None else True) if env else None,
        "flutter_speed_m_s": v if ok else None,
        "flutter_eas_m_s": eas,
        "flutter_frequency_hz": None if v is None or not ok else 5.0 + v / 1000.0,
        "mode": None if v is None or not ok else mode,
        "label": label if v is not None and ok else None,
        "crossing": None if v is None or not ok else "hard",
        "cleared": cleared,
        "margin_percent": margin,
        "min_damping": md if env and ok else None,
        "min_damping_mode": md_mode if env and ok and md is not None else None,
        "min_damping_label": None,
        "critical_damping": cd if env and ok else None,
        "critical_damping_mode": (4 if cd is not None else None) if env and ok else None,
        "mechanism": None if v is None or not ok else f"mode {mode} flutter",
        "status": status,
    }


def synthetic() -> pd.DataFrame:
    """Eight loadings x two cases x (one fixed condition + two altitudes)."""
    m0, m3 = matched_name(0.0), matched_name(3000.0)
    rows = []
    plan = {
        # no crossing anywhere, well damped: cleared, no margin, last in the order
        "a-none": {c: {FIXED: {}, m0: {"md": 0.05, "md_mode": 5}, m3: {"md": 0.06, "md_mode": 5}} for c in CASES},
        # a crossing below V_L at 3000 m (EAS 230 there): not cleared by the speed margin
        "b-below-vl": {
            "symmetric": {FIXED: {"v": 320.0}, m0: {"v": 330.0, "md": 0.02}, m3: {"v": 240.0, "md": 0.01}},
            "antisymmetric": {FIXED: {}, m0: {"md": 0.04}, m3: {"md": 0.04}},
        },
        # no crossing, but a critical root with damping 0.01 < 0.03 at sea level: damping fails
        "c-damping": {
            "symmetric": {FIXED: {}, m0: {"cd": 0.01, "md": 0.01, "md_mode": 6}, m3: {"cd": 0.02, "md": 0.02}},
            "antisymmetric": {FIXED: {}, m0: {"md": 0.05}, m3: {"md": 0.05}},
        },
        # the fixed condition not cleared (180 < 200 m/s), the envelope fine (350 m/s TAS)
        "d-fixed": {c: {FIXED: {"v": 180.0 + i}, m0: {"v": 400.0}, m3: {"v": 420.0}} for i, c in enumerate(CASES)},
        # everything cleared; critical row at the envelope (smallest margin there)
        "e-env-critical": {
            "symmetric": {FIXED: {"v": 400.0}, m0: {"v": 310.0, "cd": 0.04, "md": 0.04}, m3: {"v": 400.0}},
            "antisymmetric": {FIXED: {"v": 500.0}, m0: {"v": 320.0}, m3: {"v": 380.0}},
        },
        # a failed row (all NaN) and otherwise cleared: no verdict
        "f-failed": {
            "symmetric": {FIXED: {"status": "failed (flutter: singular)"}, m0: {"v": 400.0}, m3: {"v": 410.0}},
            "antisymmetric": {FIXED: {"v": 450.0}, m0: {"v": 420.0}, m3: {"v": 430.0}},
        },
        # a failed row and a failing one: not cleared
        "g-failed-and-bad": {
            "symmetric": {FIXED: {"status": "failed (coupling: x)"}, m0: {"v": 250.0}, m3: {"v": 400.0}},
            "antisymmetric": {FIXED: {"v": 450.0}, m0: {"v": 420.0}, m3: {"v": 430.0}},
        },
        # both speed margin and damping fail, at different altitudes and cases; least damping
        # equal at two rows (the first in boundary order, by case then altitude, is kept)
        "h-both": {
            "symmetric": {FIXED: {"v": 190.0}, m0: {"v": 500.0, "md": 0.02, "md_mode": 7}, m3: {"v": 200.0}},
            "antisymmetric": {FIXED: {}, m0: {"cd": 0.0, "md": 0.0, "md_mode": 8}, m3: {"md": 0.0, "md_mode": 9}},
        },
    }
    for cid, cases in plan.items():
        for case, conds in cases.items():
            for cond, kw in conds.items():
                rows.append(row(cid, case, cond, **kw))
    f = pd.DataFrame(rows)
    for c in ("case", "condition", "label", "crossing", "min_damping_label"):
        f[c] = f[c].astype("category")
    for c in ("mode", "min_damping_mode", "critical_damping_mode"):
        f[c] = f[c].astype("Int16")
    return f


# ----------------------------------------------------------------------------------------
# the reference: one loading at a time, from the criteria's words


def nan(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x)) or x is pd.NA


def reference(f: pd.DataFrame) -> dict[str, dict]:
    req = {matched_name(p.altitude_m): (q.eas_m_s, p.altitude_m) for p, q in zip(ENV.points, ENV.requirements())}
    out = {}
    for cid in sorted(set(f["config_id"])):
        rows = [r for r in f.to_dict("records") if r["config_id"] == cid]
        rows.sort(key=lambda r: (str(r["case"]), r["altitude_m"]))  # ties in the least damping: the first so
        verdicts, failed, judged = [], set(), []
        least = None  # (min_damping, mode, case, altitude)
        crit_least = None
        for r in rows:
            cond, ok = str(r["condition"]), r["status"] == "ok"
            v = None if nan(r["flutter_speed_m_s"]) else r["flutter_speed_m_s"]
            if cond in req:
                v_req, h = req[cond]
                eas = None if nan(r["flutter_eas_m_s"]) else r["flutter_eas_m_s"]
                if not ok:
                    verdicts += [None, None]
                    margin = None
                else:
                    speed_ok = eas is None or eas >= v_req
                    cd = r["critical_damping"]
                    damp_ok = nan(cd) or cd >= 0.03
                    verdicts += [speed_ok, damp_ok]
                    if not speed_ok:
                        failed.add("speed margin")
                    if not damp_ok:
                        failed.add("damping")
                    margin = None if eas is None else (eas / v_req - 1.0) * 100.0
                    md = r["min_damping"]
                    if not nan(md) and (least is None or md < least[0]):
                        least = (md, r["min_damping_mode"], str(r["case"]), h)
                    if not nan(cd):
                        crit_least = cd if crit_least is None else min(crit_least, cd)
                judged.append((margin, v, str(r["case"]), cond, h))
            else:
                c = None if not ok else r["cleared"]
                verdicts.append(c)
                if c is False:
                    failed.add("clearance speed")
                judged.append((None if nan(r["margin_percent"]) else r["margin_percent"], v, str(r["case"]), cond, 0.0))
        cleared = False if False in verdicts else (None if None in verdicts else True)
        inf = float("inf")
        crit = min(judged, key=lambda j: (inf if j[0] is None else j[0], inf if j[1] is None else j[1], j[2], j[3]))
        out[cid] = {
            "cleared": cleared,
            "failed": failed,
            "margin": crit[0],
            "speed": crit[1],
            "case": crit[2] if crit[1] is not None else None,
            "condition": crit[3] if crit[1] is not None else None,
            "altitude": crit[4] if crit[1] is not None else None,
            "least": least,
            "critical_damping": crit_least if least is not None else None,
            "solved": len(rows),
            "n_failed": sum(r["status"] != "ok" for r in rows),
        }
    return out


def approx(a, b) -> bool:
    if nan(a) or nan(b):
        return nan(a) and nan(b)
    return a == pytest.approx(b, rel=1e-12, abs=1e-12)


def order_keys(c: pd.DataFrame) -> list[tuple[float, float]]:
    return [
        (math.inf if nan(m) else m, math.inf if nan(v) else v)
        for m, v in zip(c["margin_percent"], c["flutter_speed_m_s"])
    ]


def check_against_reference(c: pd.DataFrame, ref: dict[str, dict], ordered: bool = True) -> None:
    assert sorted(c["config_id"]) == sorted(ref)
    for r in c.to_dict("records"):
        e = ref[r["config_id"]]
        got = None if nan(r["cleared"]) else bool(r["cleared"])
        assert got is e["cleared"], r["config_id"]
        fc = set() if nan(r["failed_criteria"]) else set(str(r["failed_criteria"]).split(", "))
        assert fc == e["failed"], r["config_id"]
        assert approx(r["margin_percent"], e["margin"]), r["config_id"]
        assert approx(r["flutter_speed_m_s"], e["speed"]), r["config_id"]
        assert (None if nan(r["critical_case"]) else str(r["critical_case"])) == e["case"], r["config_id"]
        assert (None if nan(r["critical_condition"]) else str(r["critical_condition"])) == e["condition"]
        assert approx(r["governing_altitude_m"], e["altitude"]), r["config_id"]
        if e["least"] is None:
            assert nan(r["min_damping"]) and nan(r["min_damping_case"])
        else:
            md, mode, case, h = e["least"]
            assert approx(r["min_damping"], md) and str(r["min_damping_case"]) == case, r["config_id"]
            assert approx(r["min_damping_altitude_m"], h), r["config_id"]
            assert (None if nan(r["min_damping_mode"]) else int(r["min_damping_mode"])) == (
                None if nan(mode) else int(mode)
            ), r["config_id"]
        assert approx(r["critical_damping"], e["critical_damping"]), r["config_id"]
        assert int(r["solved"]) == e["solved"] and int(r["failed"]) == e["n_failed"], r["config_id"]
    if ordered:  # most critical first: by margin, then flutter speed, loadings without a margin after
        assert order_keys(c) == sorted(order_keys(c))


def expected_violations(f: pd.DataFrame) -> set[tuple]:
    """(check, case, config_id, value rounded) of every violation the criteria give."""
    req = {matched_name(p.altitude_m): q.eas_m_s for p, q in zip(ENV.points, ENV.requirements())}
    out = set()
    recs = f.to_dict("records")
    for r in recs:
        if str(r["condition"]) == FIXED and r["cleared"] is False:
            out.add((f"flutter clearance ({FIXED})", str(r["case"]), r["config_id"], round(r["flutter_speed_m_s"], 9)))
    for cid in set(f["config_id"]):
        for case in CASES:
            env = [r for r in recs if r["config_id"] == cid and str(r["case"]) == case and str(r["condition"]) in req]
            ok = [r for r in env if r["status"] == "ok"]
            slow = [r for r in ok if not nan(r["flutter_eas_m_s"]) and r["flutter_eas_m_s"] < req[str(r["condition"])]]
            if slow:
                w = min(slow, key=lambda r: r["flutter_eas_m_s"] / req[str(r["condition"])])
                cond = str(w["condition"])
                out.add((f"MIL-A-8870C speed margin ({cond})", case, cid, round(w["flutter_eas_m_s"], 9)))
            weak = [r for r in ok if not nan(r["critical_damping"]) and r["critical_damping"] < 0.03]
            if weak:
                w = min(weak, key=lambda r: r["critical_damping"])
                out.add((f"MIL-A-8870C damping ({w['condition']})", case, cid, round(w["critical_damping"], 9)))
    return out


def got_violations(v: pd.DataFrame) -> set[tuple]:
    return {(r["check"], str(r["case"]), r["config_id"], round(r["value"], 9)) for r in v.to_dict("records")}


# ----------------------------------------------------------------------------------------


def test_the_column_wise_clearance_gives_the_per_loading_verdicts():
    f = synthetic()
    bnd = boundary(f, ENV)
    assert len(bnd) == 8 * 2 * 2  # one row per (loading, case, altitude)
    c = clearance(f, bnd, ENV)
    ref = reference(f)
    check_against_reference(c, ref)
    # the edge cases say what they are meant to
    by = c.set_index("config_id")
    assert by.at["a-none", "cleared"] is True and nan(by.at["a-none", "margin_percent"])
    assert c["config_id"].iloc[-1] == "a-none" or nan(c["margin_percent"].iloc[-1])
    assert by.at["b-below-vl", "failed_criteria"] == "speed margin"
    assert by.at["c-damping", "failed_criteria"] == "damping"
    assert by.at["d-fixed", "failed_criteria"] == "clearance speed"
    assert by.at["e-env-critical", "cleared"] is True
    assert str(by.at["e-env-critical", "critical_condition"]) == matched_name(0.0)
    assert by.at["f-failed", "cleared"] is None
    assert by.at["g-failed-and-bad", "cleared"] is False
    assert by.at["h-both", "failed_criteria"] == "speed margin, damping, clearance speed"
    assert str(by.at["h-both", "min_damping_case"]) == "antisymmetric" and by.at["h-both", "min_damping_mode"] == 8


def test_the_flutter_violations_are_those_of_the_criteria():
    f = synthetic()
    v = flutter_violations(f, bnd=boundary(f, ENV))
    assert got_violations(v) == expected_violations(f)
    assert list(v["margin"]) == sorted(v["margin"])  # worst first


# the checks: two loadings per batch, wing torsion/bending frequencies by construction
FREQ = {  # config_id -> (bending Hz, torsion Hz)
    "a-none": (4.0, 8.0),
    "b-below-vl": (4.0, 5.0),  # ratio 1.25 < 1.5
    "c-damping": (2.5, 6.0),  # bending below 3 Hz
    "d-fixed": (4.0, 9.0),
    "e-env-critical": (3.5, 5.6),  # ratio 1.6
    "f-failed": (4.0, 5.9),  # ratio 1.475 < 1.5
    "g-failed-and-bad": (2.9, 4.0),  # both
    "h-both": (5.0, 9.0),
}
CHECKS = [
    RatioBand(
        "ratio", ("symmetric",), numerator="wing torsion 1", denominator="wing bending 1", min=1.5, max=float("inf")
    ),
    MinFrequency("bending", None, label="wing bending 1", min_hz=3.0),
]


def frequencies(ids) -> pd.DataFrame:
    rows = []
    for cid in ids:
        b, t = FREQ[cid]
        for case in CASES:
            for mode, (lab, hz) in enumerate((("wing bending 1", b), ("wing torsion 1", t), (None, 12.0)), start=1):
                rows.append(
                    {
                        "config_id": cid,
                        "case": case,
                        "mode": mode,
                        "label": lab,
                        "label_kind": None if lab is None else "aircraft",
                        "label_station": None,
                        "label_store": None,
                        "frequency_hz": hz,
                        "label_mac": 0.99,
                    }
                )
    return pd.DataFrame(rows)


def write_run(out: Path, f: pd.DataFrame, partitioned: bool) -> None:
    """A run folder of the synthetic tables: one file each, or flutter and frequencies as
    partitioned folders of two batches (four loadings each)."""
    out.mkdir(parents=True)
    ids = sorted(set(f["config_id"]))
    batches = [ids[:4], ids[4:]]
    fr = frequencies(ids)
    conf = pd.DataFrame({"config_id": ids, "inboard": ["mk84"] * len(ids), "tip": ["empty"] * len(ids)})
    write_table(pa.Table.from_pandas(conf, preserve_index=False), out / "configurations.parquet")
    if not partitioned:
        write_table(pa.Table.from_pandas(f, preserve_index=False), out / "flutter.parquet")
        write_table(pa.Table.from_pandas(fr, preserve_index=False), out / "frequencies.parquet")
        return
    for name, t in (("flutter", f), ("frequencies", fr)):
        w = DatasetWriter(out / f"{name}.parquet", None, name, CASES, len(batches))
        for case in CASES:
            for b, members in enumerate(batches):
                part = t[(t["case"].astype(str) == case) & t["config_id"].isin(members)]
                w.write(pa.Table.from_pandas(part, preserve_index=False), case, b)
        w.close()


def spec():
    cond = SimpleNamespace(name=FIXED, mach=0.8, density_kg_m3=1.225, altitude_m=0.0, clearance_speed_m_s=V_CLEAR)
    return SimpleNamespace(
        envelope=ENV, fraction=1.0, conditions=(cond,), speed_min_m_s=100.0, speed_max_m_s=600.0, modes=10
    )


@pytest.mark.parametrize("partitioned", [False, True], ids=["one file", "partitioned"])
def test_the_judge_stage_reads_part_by_part_and_gives_the_same_verdicts(tmp_path, partitioned):
    f = synthetic()
    out = tmp_path / "run"
    write_run(out, f, partitioned)
    j = judge_stage(out, CHECKS, CASES, len(FREQ), spec(), ["tip", "inboard"])
    c = pd.read_parquet(out / "clearance.parquet")
    check_against_reference(c, reference(f), ordered=not partitioned)
    if partitioned:  # batch by batch (four loadings each), each batch most critical first
        ids = sorted(FREQ)
        assert set(c["config_id"][:4]) == set(ids[:4]) and set(c["config_id"][4:]) == set(ids[4:])
        for part in (c[:4], c[4:]):
            assert order_keys(part) == sorted(order_keys(part))
    v = pd.read_parquet(out / "violations.parquet")
    fl = v[v["type"].isin(["flutter", "damping"])]
    assert got_violations(fl) == expected_violations(f)
    # the checks, against the frequencies by construction
    ratio_bad = {cid for cid, (b, t) in FREQ.items() if t / b < 1.5}
    low = {cid for cid, (b, t) in FREQ.items() if b < 3.0}
    got = v[~v["type"].isin(["flutter", "damping"])]
    assert set(got[got["check"] == "ratio"]["config_id"]) == ratio_bad
    assert set(got[(got["check"] == "bending")]["config_id"]) == low
    assert len(got[got["check"] == "bending"]) == 2 * len(low)  # in both cases
    verdicts = {(x.check, x.case): x for x in j.checks}
    assert set(verdicts) == {("ratio", "symmetric"), ("bending", "symmetric"), ("bending", "antisymmetric")}
    r = verdicts[("ratio", "symmetric")]
    assert (r.judged, r.violations, r.loadings) == (8, len(ratio_bad), len(ratio_bad))
    worst = min(t / b - 1.5 for b, t in FREQ.values())
    assert r.worst_margin == pytest.approx(worst)
    b = verdicts[("bending", "antisymmetric")]
    assert (b.judged, b.not_judged, b.failed, b.violations) == (8, 0, 0, len(low))
    assert j.violations == len(v)
    # run.json's figures
    s = j.flutter
    assert s.rows == len(f) and s.loading_cases == 16 and s.failed == 2
    assert s.loadings == 8 and s.loadings_not_cleared == sum(e["cleared"] is False for e in reference(f).values())
    crossing = f.dropna(subset=["flutter_speed_m_s"])
    assert s.lowest.flutter_speed_m_s == crossing["flutter_speed_m_s"].min()
    # the least-cleared loadings per case: that case's loadings with a crossing, by margin
    for case in CASES:
        mine = [x for x in s.critical if x.case == case]
        assert [x.rank for x in mine] == list(range(1, len(mine) + 1))
        margins = [math.inf if x.margin_percent is None else x.margin_percent for x in mine]
        assert margins == sorted(margins)
        assert len(mine) == crossing[crossing["case"] == case]["config_id"].nunique()
        assert all(x.loading == {"inboard": "mk84"} for x in mine)


def test_a_partitioned_run_and_a_single_file_give_the_same_tables(tmp_path):
    f = synthetic()
    tables = {}
    for partitioned in (False, True):
        out = tmp_path / str(partitioned)
        write_run(out, f, partitioned)
        judge_stage(out, CHECKS, CASES, len(FREQ), spec(), ["tip", "inboard"])
        tables[partitioned] = {
            n: pd.read_parquet(out / f"{n}.parquet") for n in ("clearance", "boundary", "violations")
        }
    keys = {"clearance": ["config_id"], "boundary": ["config_id", "case", "altitude_m"]}
    keys["violations"] = ["check", "case", "config_id", "label"]
    for n, k in keys.items():
        a, b = (tables[p][n].astype(object) for p in (False, True))
        a, b = (t.sort_values(k, key=lambda s: s.astype(str)).reset_index(drop=True) for t in (a, b))
        pd.testing.assert_frame_equal(a, b, check_exact=True)
