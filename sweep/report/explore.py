"""The report's interactive views: one Plotly figure of the loadings (flutter margin,
true or equivalent flutter airspeed against total store mass), filters by station
store, case, flight condition and verdict, the table of the loadings that match, and
the V-g / V-f curves of a loading chosen by a click.

Everything is in the page: Plotly's own JavaScript once (``include_plotlyjs=True``),
the loadings as one JSON block, and a few dozen lines of glue (:data:`GLUE`) that
filter the rows, restyle the figure and fill the table.  Nothing is fetched.

What is embedded is bounded whatever the size of the sweep: at most
:data:`MAX_LOADINGS` loadings (every one when the run has fewer; else the
:data:`MAX_LOADINGS` // 2 least cleared and a seeded random sample of the others,
said on the page), with every (case, condition) row of each, and the V-g curves
vg.parquet holds (the audited loadings and each case's least cleared ones,
sweep.runner.vg.LEAST_CLEARED).  The Parquet tables hold the rest.

Equivalent airspeed: EAS = TAS sqrt(rho / rho_0), rho_0 = 1.225 kg/m^3 (ISA sea level).
"""

from __future__ import annotations

import html
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sweep.records import RunRecord

__all__ = [
    "CRITERIA",
    "MAX_LOADINGS",
    "boundary_figure",
    "embedded",
    "mechanism_words",
    "with_boundary",
    "RHO0",
    "TABLE_ROWS",
    "Explorer",
    "explorer",
    "mechanisms",
    "vg_figure",
]

RHO0 = 1.225  # kg/m^3, ISA sea-level density
MAX_LOADINGS = 4000  # loadings embedded in the page at most
TABLE_ROWS = 200  # rows of the table drawn at once (the count says how many match)
SEED = 20240601
_E = html.escape

GREEN, RED, GREY = "#1e8449", "#b03a2e", "#7f8c8d"


@dataclass(frozen=True)
class Explorer:
    """The HTML of the interactive section and what it embeds (for the summary and the tests)."""

    html: str
    loadings_shown: int  # loadings embedded
    loadings_total: int  # loadings solved for flutter
    sampled: bool
    vg_loadings: tuple[str, ...]  # loadings whose V-g can be shown


def mechanism_words(text: str) -> str:
    """A mechanism without its numbers, to group rows by: flutter.parquet's ``wing bending 1
    (61 %) + mode 5 ~ midwing gbu31 pitch (30 %) [88 % store energy in midwing gbu31],
    coalescence at 4.85 Hz`` reads ``wing bending 1 + midwing gbu31 pitch, coalescence``; the
    names keep their digits."""
    t = re.sub(r"\s*\(\s*[-+]?\d+(\.\d+)?\s*%\s*\)", "", text)  # the shares
    t = re.sub(r"\s*\[[^\]]*\]", "", t)  # the store energy
    t = re.sub(r"\s+at\s+[-+]?\d+(\.\d+)?\s*Hz\s*$", "", t)  # "coalescence at 4.85 Hz": the kind stays
    t = re.sub(r"\bmode \d+ ~ ", "", t)  # an unlabelled mode by what it resembles
    return re.sub(r"\s+", " ", t).strip(" ,;")


def mechanisms(f: pd.DataFrame, modes: pd.DataFrame | None) -> pd.DataFrame:
    """What flutters, in words, per row of ``f`` (flutter.parquet): columns ``text`` (the
    row's words) and ``what`` (the same without the row's numbers, to group rows by).

    The run's ``mechanism`` column when it wrote one; else the unstable mode's label with
    the share of its kinetic energy in the stores, or, for a mode without a label, the
    reference it resembles most (frequencies.parquet's ``candidate``, with its MAC) and the
    station holding most of the store energy.  ``modes``: frequencies.parquet's config_id,
    case, mode, candidate, candidate_mac, store_energy_fraction, station_max (None: labels
    only).  Rows without a crossing have neither."""
    if "mechanism" in f.columns and f["mechanism"].notna().any():
        text = f["mechanism"].astype(object).where(f["mechanism"].notna(), None)
        what = text.map(lambda t: mechanism_words(t) if isinstance(t, str) else None).astype(object)
        what = what.where(what.notna(), None)
        return pd.DataFrame({"text": text, "what": what}, index=f.index)
    key = ["config_id", "case", "mode"]
    g = f[key + ["label", "flutter_frequency_hz"]].astype({"config_id": str, "case": str})
    g = g.assign(label=g["label"].astype(object), mode=g["mode"].astype(float)).reset_index(drop=True)
    if modes is not None and len(modes):
        g = g.merge(modes.astype({"config_id": str, "case": str}).drop_duplicates(key), on=key, how="left")
    for c in ("candidate", "station_max"):
        g[c] = g[c].astype(object) if c in g else None
    for c in ("candidate_mac", "store_energy_fraction"):
        g[c] = g[c].astype(float) if c in g else np.nan
    ok = g["mode"].notna() & g["flutter_frequency_hz"].notna()
    sef = g["store_energy_fraction"]
    has_e = np.isfinite(sef)
    energy = pd.Series(np.where(has_e, (100 * sef.fillna(0)).round().astype(int).astype(str) + " % store energy", ""))
    at = g["station_max"].where(g["station_max"].map(lambda x: isinstance(x, str)) & (sef >= 0.05))
    at_text = pd.Series(np.where(at.notna(), ", mostly " + at.fillna(""), ""))
    labelled = g["label"].map(lambda x: isinstance(x, str))
    cand = g["candidate"].where(g["candidate"].map(lambda x: isinstance(x, str)))
    mode_n = g["mode"].fillna(0).astype(int).astype(str)
    mixed_what = np.where(cand.notna(), "mixed mode like " + cand.fillna(""), "mixed mode") + np.where(
        at.notna(), ", store energy mostly at " + at.fillna(""), ""
    )
    like = np.where(
        cand.notna(),
        "most like " + cand.fillna("") + " (MAC " + g["candidate_mac"].map(lambda x: f"{x:.2f}") + ")",
        "like no reference",
    )
    mixed_text = "mixed mode " + mode_n + ", " + like + np.where(has_e, "; " + energy + at_text, "")
    lab = g["label"].where(labelled, "")
    labelled_text = lab + np.where(has_e, " (" + energy + ")", "")
    hz = "; " + g["flutter_frequency_hz"].map(lambda x: f"{x:.2f}") + " Hz"
    text = pd.Series(np.where(labelled, labelled_text, mixed_text), dtype=object) + hz
    what = pd.Series(np.where(labelled, lab, mixed_what), dtype=object)
    return pd.DataFrame(
        {"text": text.where(ok.to_numpy(), None).to_numpy(), "what": what.where(ok.to_numpy(), None).to_numpy()},
        index=f.index,
    )


#: the criteria a row can fail, as bits of the glue's ``fc`` (flutter.parquet's fixed
#: conditions: the clearance speed; an envelope altitude: the speed margin and the damping
#: of boundary.parquet)
CRITERIA = {"clearance speed": 1, "speed margin": 2, "damping": 4}


def with_boundary(f: pd.DataFrame, bnd: pd.DataFrame | None) -> pd.DataFrame:
    """flutter.parquet's rows (config_id, case, condition as str) with ``failed``, the bits
    of :data:`CRITERIA` each row fails; the rows of an envelope altitude take their verdict
    and margin from boundary.parquet ``bnd`` (``cleared``, ``margin_percent`` against the
    enlarged envelope in EAS, ``speed_cleared``, ``damping_cleared``), the others keep
    flutter.parquet's against the condition's clearance speed."""
    f = f.copy()
    failed = np.where(f["cleared"].eq(False).to_numpy(), CRITERIA["clearance speed"], 0)
    if bnd is not None and len(bnd):
        key = ["config_id", "case", "condition"]
        b = bnd.astype({"config_id": str, "case": str, "condition": str}).drop_duplicates(key).set_index(key)
        idx = pd.MultiIndex.from_frame(f[key])
        hit = b.reindex(idx)
        on = hit["cleared"].notna().to_numpy() | hit["margin_percent"].notna().to_numpy()
        bits = np.where(hit["speed_cleared"].eq(False).to_numpy(), CRITERIA["speed margin"], 0) | np.where(
            hit["damping_cleared"].eq(False).to_numpy() if "damping_cleared" in hit else False, CRITERIA["damping"], 0
        )
        f["cleared"] = np.where(on, hit["cleared"].astype(object).to_numpy(), f["cleared"].astype(object).to_numpy())
        f["margin_percent"] = np.where(on, hit["margin_percent"].to_numpy(dtype=float), f["margin_percent"])
        failed = np.where(on, bits, failed)
    f["failed"] = failed.astype(int)
    return f


def embedded(clear: pd.DataFrame) -> tuple[pd.Index, bool]:
    """The loadings embedded: all, or the MAX_LOADINGS // 2 least cleared and a seeded sample of the rest."""
    ids = pd.Index(clear["config_id"].astype(str))
    if len(ids) <= MAX_LOADINGS:
        return ids, False
    worst = ids[: MAX_LOADINGS // 2]  # clearance.parquet is sorted most critical first
    rest = ids[MAX_LOADINGS // 2 :]
    rng = np.random.default_rng(SEED)
    more = rest[np.sort(rng.choice(len(rest), MAX_LOADINGS - len(worst), replace=False))]
    return worst.append(more), True


def _r(x, nd: int) -> list:
    a = np.asarray(x, dtype=float)
    return [None if not np.isfinite(v) else round(float(v), nd) for v in a]


def _limits(info: RunRecord) -> dict[str, float | None]:
    return {c.name: c.clearance_speed_m_s for c in (info.flutter.conditions if info.flutter else ())}


def vg_figure(v: pd.DataFrame, row: dict, clearance_m_s: float | None, title: str, names: dict[int, str]):
    """The V-g (top) and V-f (bottom) figure of one loading at one case and condition
    (its rows ``v`` of vg.parquet): every root, the one that goes unstable (``row['mode']``)
    bold red, the clearance speed a dashed vertical line, the flutter point a star on both.
    ``names``: root -> legend text.  The damping axis covers every root down to g = -0.5
    and the unstable root up to g = 1 (real roots can run far beyond)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.06)
    bold = None if row.get("mode") is None or pd.isna(row.get("mode")) else int(row["mode"])
    palette = ["#2c7fb8", "#7fcdbb", "#fdae61", "#5e3c99", "#1b9e77", "#e7298a", "#66a61e", "#a6761d", "#666666"]
    lo, hi = 0.0, 0.05
    for i, (root, g) in enumerate(v.groupby("root", sort=True)):
        g = g.sort_values("speed_m_s")
        on = int(root) == bold
        line = {"width": 3.2, "color": RED} if on else {"width": 1.2, "color": palette[i % len(palette)]}
        name = names.get(int(root), f"root {int(root)}")
        common = {"x": _r(g["speed_m_s"], 2), "mode": "lines", "line": line, "legendgroup": str(root)}
        fig.add_trace(go.Scatter(y=_r(g["damping_g"], 5), name=name, **common), row=1, col=1)
        fig.add_trace(go.Scatter(y=_r(g["frequency_hz"], 4), name=name, showlegend=False, **common), row=2, col=1)
        d = g["damping_g"].to_numpy(dtype=float)
        d = d[np.isfinite(d)]
        if len(d):
            lo = min(lo, max(float(d.min()), -0.5))
            if on:
                hi = max(hi, min(float(d.max()), 1.0))
    vf = row.get("flutter_speed_m_s")
    if vf is not None and np.isfinite(vf):
        ff = row.get("flutter_frequency_hz")
        star = {"symbol": "star", "size": 14, "color": "#111", "line": {"color": "#fff", "width": 1}}
        fig.add_trace(
            go.Scatter(x=[vf], y=[0.0], mode="markers", marker=star, name=f"flutter {vf:.1f} m/s, {ff:.2f} Hz"),
            row=1,
            col=1,
        )
        fig.add_trace(go.Scatter(x=[vf], y=[ff], mode="markers", marker=star, showlegend=False), row=2, col=1)
    if clearance_m_s is not None:
        for r in (1, 2):
            fig.add_vline(x=clearance_m_s, line={"dash": "dash", "color": RED, "width": 1.5}, row=r, col=1)
        fig.add_annotation(
            x=clearance_m_s, y=1.0, yref="y domain", text=f"clearance {clearance_m_s:.1f} m/s", showarrow=False,
            xanchor="right", yanchor="top", font={"color": RED, "size": 11}, row=1, col=1,
        )  # fmt: skip
    fig.add_hline(y=0.0, line={"color": "#222", "width": 1}, row=1, col=1)
    pad = 0.05 * (hi - lo)
    fig.update_yaxes(title_text="damping g", range=[lo - pad, hi + pad], row=1, col=1)
    fig.update_yaxes(title_text="frequency [Hz]", row=2, col=1)
    fig.update_xaxes(title_text="true airspeed [m/s]", row=2, col=1)
    fig.update_layout(
        title={"text": title, "font": {"size": 13}},
        height=560,
        margin={"l": 60, "r": 10, "t": 50, "b": 45},
        legend={"x": 1.01, "y": 1.0, "font": {"size": 10}},
        hovermode="x unified",
    )
    return fig


def _vg_specs(vg: pd.DataFrame | None, rows: pd.DataFrame, limits: dict, names_of) -> dict[str, dict]:
    """Per (loading, case) with curves in vg.parquet: the figure at that loading's critical
    condition in that case, as Plotly JSON (without the template), keyed "config_id|case"."""
    import plotly.io as pio

    if vg is None or vg.empty:
        return {}
    v = vg.astype({"config_id": str, "case": str, "condition": str})
    have = set(zip(v["config_id"], v["case"], v["condition"]))
    out = {}
    grouped = {k: g for k, g in v.groupby(["config_id", "case", "condition"], sort=False)}
    with_curves = pd.MultiIndex.from_frame(rows[["config_id", "case"]].astype(str)).isin(
        pd.MultiIndex.from_frame(v[["config_id", "case"]]).unique()
    )
    rows = rows[with_curves]  # the other (loading, case)s have no curves to show
    for (cid, case), g in rows.groupby(["config_id", "case"], sort=False):
        g = g.sort_values(["margin_percent", "flutter_speed_m_s", "condition"], na_position="last", kind="stable")
        pick = next((r for r in g.to_dict("records") if (cid, case, r["condition"]) in have), None)
        if pick is None:
            continue
        cond = pick["condition"]
        curves = grouped[(cid, case, cond)].drop_duplicates(["root", "speed_m_s"])
        title = f"{cid}: {case}, {cond}" + (
            f", flutter {pick['flutter_speed_m_s']:.1f} m/s" if pd.notna(pick["flutter_speed_m_s"]) else ", no flutter"
        )
        fig = vg_figure(curves, pick, limits.get(cond), title, names_of(curves, pick))
        spec = json.loads(pio.to_json(fig, validate=False))
        spec["layout"].pop("template", None)
        out[f"{cid}|{case}"] = spec
    return out


def boundary_figure(bnd: pd.DataFrame, ids: pd.Index, describe) -> str:
    """The flutter boundary against the envelope (boundary.parquet): the limit speed V_L and
    the enlarged envelope V_req (EAS against altitude), and each loading of ``ids`` at each
    envelope altitude, its lowest matched flutter EAS over the cases, green where cleared
    there, red where not; the five least cleared drawn as lines.  A div for a page that
    already holds Plotly's JavaScript."""
    import plotly.graph_objects as go

    b = bnd.astype({"config_id": str, "case": str})
    b = b[b["config_id"].isin(set(ids))]
    env = b.groupby("altitude_m")[["limit_eas_m_s", "required_eas_m_s"]].first().sort_index()
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=env["limit_eas_m_s"], y=env.index, mode="lines+markers", name="V_L (limit), EAS",
                             line={"color": "#111", "width": 2}))  # fmt: skip
    fig.add_trace(go.Scatter(x=env["required_eas_m_s"], y=env.index, mode="lines", name="V_req (enlarged envelope)",
                             line={"color": RED, "dash": "dash", "width": 2}))  # fmt: skip
    per = b.sort_values("flutter_eas_m_s", na_position="last").groupby(["config_id", "altitude_m"], sort=False)
    low = per.head(1).assign(ok=per["cleared"].transform(lambda x: bool(x.eq(True).all())))
    for ok, colour, name in ((True, GREEN, "cleared there"), (False, RED, "not cleared there")):
        g = low[low["ok"] == ok].dropna(subset=["flutter_eas_m_s"])
        fig.add_trace(
            go.Scatter(
                x=_r(g["flutter_eas_m_s"], 1),
                y=g["altitude_m"].tolist(),
                mode="markers",
                name=f"{name} ({len(g):,})",
                marker={"color": colour, "size": 5, "opacity": 0.5},
                hovertext=[f"{c} ({describe(c)})" for c in g["config_id"]],
                hovertemplate="%{hovertext}<br>flutter %{x:.1f} m/s EAS at %{y:.0f} m<extra></extra>",
            )
        )
    worst = low.groupby("config_id")["margin_percent"].min().sort_values().head(5).index
    for cid in worst:
        g = low[low["config_id"] == cid].sort_values("altitude_m")
        fig.add_trace(go.Scatter(x=_r(g["flutter_eas_m_s"], 1), y=g["altitude_m"].tolist(), mode="lines",
                                 name=f"{cid}", line={"width": 1.2}, hovertext=describe(cid)))  # fmt: skip
    fig.update_layout(
        height=460, template="simple_white", margin={"l": 60, "r": 10, "t": 30, "b": 45},
        xaxis_title="equivalent airspeed [m/s]", yaxis_title="altitude [m]",
        legend={"x": 1.01, "y": 1.0, "font": {"size": 10}},
    )  # fmt: skip
    return fig.to_html(full_html=False, include_plotlyjs=False, div_id="sweep-boundary", config={"displaylogo": False})


def _condition(name: str, tas: float | None, rho: float) -> dict:
    """A flight condition for the glue: its clearance speed, TAS and EAS, and sigma^(1/2) = sqrt(rho / rho_0)."""
    sigma = float(np.sqrt(rho / RHO0))
    return {"name": name, "tas": tas, "eas": None if tas is None else round(tas * sigma, 2), "sigma": sigma}


def _chips(key: str, label: str, values: list[tuple[str, str]]) -> str:
    """A row of filter buttons; the first is active."""
    b = "".join(
        f'<button type="button" class="chip{" on" if i == 0 else ""}" data-key="{_E(key)}" data-value="{_E(v)}">'
        f"{_E(t)}</button>"
        for i, (v, t) in enumerate(values)
    )
    return f'<div class="chips"><span class="chipname">{_E(label)}</span>{b}</div>'


def explorer(
    f: pd.DataFrame,
    clear: pd.DataFrame,
    conf: pd.DataFrame,
    stations: list[str],
    info: RunRecord,
    vg: pd.DataFrame | None,
    bnd: pd.DataFrame | None = None,
    describe=None,
    total: int | None = None,
) -> Explorer:
    """The interactive section for flutter.parquet ``f`` (with the columns ``mechanism_text``
    and ``mechanism_what`` of :func:`mechanisms`), its clearance per loading ``clear``,
    configurations.parquet ``conf`` (indexed by config_id), the station columns, run.json
    ``info``, vg.parquet and boundary.parquet (or None), and ``describe(config_id)``, the
    loading in words (for the boundary figure).  ``total``: the run's loadings when ``clear``
    holds only the ones to embed (a large run, :mod:`sweep.report.digest`: the least cleared
    first, then a sample)."""
    import plotly.graph_objects as go

    ids, sampled = embedded(clear)
    if total is not None and total > len(ids):
        sampled = True
    pos = pd.Series(np.arange(len(ids)), index=ids)
    f = f.assign(
        config_id=f["config_id"].astype(str),
        case=f["case"].astype(str),
        condition=f["condition"].astype(str),
    )
    rows = f[f["config_id"].isin(pos.index)]
    limits = _limits(info)
    cases = list(dict.fromkeys(rows["case"]))
    conds = [c for c in limits if c in set(rows["condition"])] + sorted(set(rows["condition"]) - set(limits))
    mech_names = sorted({m for m in rows["mechanism_what"] if isinstance(m, str)})
    mech_pos = {m: i for i, m in enumerate(mech_names)}
    sub = conf.loc[ids]
    stores = {s: list(dict.fromkeys(["empty", *sorted(set(sub[s].astype(str)) - {"empty"})])) for s in stations}

    tas = rows["flutter_speed_m_s"].to_numpy(dtype=float)
    ok = rows["cleared"].astype(object)
    vg_specs = _vg_specs(vg, rows, limits, _root_names(rows))
    vg_ids = sorted({k.split("|")[0] for k in vg_specs})
    cond_rho = rows.groupby("condition")["density_kg_m3"].first()
    data = {
        "stations": stations,
        "stores": stores,
        "cases": cases,
        "conds": [_condition(c, limits.get(c), float(cond_rho[c])) for c in conds],
        "vmax": info.flutter.speed_max_m_s if info.flutter else None,
        "mech": mech_names,
        "L": {
            "id": list(ids),
            "mass": _r(sub["total_store_mass_kg"], 1),
            "st": {s: [stores[s].index(str(x)) for x in sub[s]] for s in stations},
            "vg": [int(i in set(vg_ids)) for i in ids],
        },
        "R": {
            "l": pos.loc[rows["config_id"]].astype(int).tolist(),
            "c": [cases.index(c) for c in rows["case"]],
            "k": [conds.index(c) for c in rows["condition"]],
            "v": _r(tas, 2),
            "m": _r(rows["margin_percent"], 2),
            "fq": _r(rows["flutter_frequency_hz"], 3),
            "ok": [None if pd.isna(x) else int(bool(x)) for x in ok],
            "x": [mech_pos.get(m, -1) if isinstance(m, str) else -1 for m in rows["mechanism_what"]],
            "fc": rows["failed"].astype(int).tolist() if "failed" in rows else [0] * len(rows),
        },
        "vg": vg_specs,
        "table_rows": TABLE_ROWS,
    }
    hover = (
        "<b>%{customdata[0]}</b><br>%{customdata[1]}<br>store mass %{x:.0f} kg<br>%{customdata[2]}, "
        "%{customdata[3]}<br>%{customdata[4]}<br>margin %{customdata[5]} %, V<sub>f</sub> %{customdata[6]} m/s TAS, "
        "%{customdata[7]} m/s EAS<br>%{customdata[8]}<extra></extra>"
    )
    traces = [
        ("cleared", {"color": GREEN, "size": 6, "opacity": 0.65}),
        ("not cleared", {"color": RED, "size": 6, "opacity": 0.75}),
        ("no verdict", {"color": GREY, "size": 6, "opacity": 0.65}),
        ("no crossing in the speed range", {"color": GREEN, "size": 8, "symbol": "triangle-up-open"}),
    ]
    fig = go.Figure([go.Scatter(x=[], y=[], mode="markers", name=n, marker=m, hovertemplate=hover) for n, m in traces])
    fig.update_layout(
        height=520,
        margin={"l": 60, "r": 10, "t": 40, "b": 45},
        xaxis_title="total store mass [kg]",
        yaxis_title="flutter margin [%]",
        legend={"orientation": "h", "x": 0.0, "y": 1.02, "yanchor": "bottom"},
        template="simple_white",
        clickmode="event",
        hovermode="closest",
    )
    fig.update_xaxes(showgrid=True, gridcolor="#eee")
    fig.update_yaxes(showgrid=True, gridcolor="#eee")
    plot = fig.to_html(
        full_html=False,
        include_plotlyjs=True,
        div_id="sweep-scatter",
        config={"displaylogo": False, "responsive": True},
    )
    chips = _chips("verdict", "verdict", [("all", "all"), ("0", "not cleared"), ("1", "cleared"), ("n", "no verdict")])
    chips += _chips("case", "case", [("all", "all")] + [(str(i), c) for i, c in enumerate(cases)])
    chips += _chips("cond", "condition", [("all", "all")] + [(str(i), c) for i, c in enumerate(conds)])
    for s in stations:
        chips += _chips(f"st:{s}", s, [("all", "any")] + [(str(i), x) for i, x in enumerate(stores[s])])
    bits = int(np.bitwise_or.reduce(rows["failed"].to_numpy())) if "failed" in rows and len(rows) else 0
    if bits:
        crit = [(str(b), f"failed by {n}") for n, b in CRITERIA.items() if bits & b]
        chips += _chips("crit", "criterion", [("all", "any")] + crit)
    chips += _chips("y", "plot", [("m", "margin [%]"), ("v", "flutter TAS [m/s]"), ("e", "flutter EAS [m/s]")])
    n_all = len(clear) if total is None else total
    note = (
        f"All {n_all:,} loadings of the run are here."
        if not sampled
        else f"{len(ids):,} of the {n_all:,} loadings are here: the {MAX_LOADINGS // 2:,} least cleared and "
        f"{len(ids) - MAX_LOADINGS // 2:,} drawn at random from the others (seed {SEED}); clearance.parquet and "
        "flutter.parquet hold every one."
    )
    cols = [
        ("id", "loading"),
        ("desc", "stores"),
        ("mass", "store mass [kg]"),
        ("ok", "verdict"),
        ("m", "margin [%]"),
        ("v", "V<sub>f</sub> TAS [m/s]"),
        ("e", "V<sub>f</sub> EAS [m/s]"),
        ("fq", "f<sub>f</sub> [Hz]"),
        ("c", "case"),
        ("k", "condition"),
        ("x", "what flutters"),
        ("vg", "V-g"),
    ]
    head = "".join(f'<th data-col="{k}" title="sort">{t}</th>' for k, t in cols)
    vg_note = (
        f"V-g curves are stored for {len(vg_ids)} of these loadings (the audited ones and each case's least "
        "cleared, vg.parquet), marked in the V-g column and ringed in the figure; click one in the figure or the "
        "table to see its V-g and V-f."
        if vg_ids
        else "This run stored no V-g curves (vg.parquet)."
    )
    body = (
        f'<div class="filters">{chips}</div>'
        f'<p class="count"><span id="match-count"></span> {_E(note)}</p>'
        f'<div class="explore"><div class="plot">{plot}</div>'
        f'<div class="vgbox"><div id="sweep-vg"></div><p id="vg-note" class="load"></p></div></div>'
        f"<p>{_E(vg_note)} Margin = (V<sub>f</sub> / V<sub>clearance</sub> - 1) x 100 (at an envelope altitude, "
        "(V<sub>f,EAS</sub> / V<sub>req,EAS</sub> - 1) x 100) at the loading's critical (case, condition) among "
        "those the filters keep; EAS = TAS sqrt(&rho; / 1.225 kg/m<sup>3</sup>).</p>"
        f'<div class="tablebar"><input id="table-filter" type="search" placeholder="filter the table: loading, '
        'store, mode" size="40"> <span id="table-count"></span></div>'
        f'<div class="tablewrap"><table id="loadings" class="wide"><thead><tr>{head}</tr></thead>'
        "<tbody></tbody></table></div>"
        + (
            "<h3>The flutter boundary against the envelope</h3>"
            + boundary_figure(bnd, ids, describe or str)
            + "<p>Each loading's lowest matched flutter speed (EAS) over its cases at each envelope altitude of "
            "boundary.parquet, against the limit speed V<sub>L</sub> and the envelope enlarged by the criterion's "
            "margin (V<sub>req</sub>); lines: the five least cleared.</p>"
            if bnd is not None and len(bnd)
            else ""
        )
        + f'<script type="application/json" id="sweep-data">{_json(data)}</script>'
        f"<script>{GLUE}</script>"
    )
    return Explorer(body, len(ids), n_all, sampled, tuple(vg_ids))


def _json(data) -> str:
    """JSON safe inside a <script> element."""
    return json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def _short(text: str, n: int = 34) -> str:
    return text if len(text) <= n else text[: n - 1].rstrip() + "\u2026"


def _root_names(rows: pd.DataFrame):
    """Legend text of each root of a V-g figure: its label in vg.parquet, the mechanism for
    the unstable root when the label is missing, else "root N (unlabelled)"."""

    def names(curves: pd.DataFrame, pick: dict) -> dict[int, str]:
        out = {}
        for root, lab in curves.groupby("root")["label"].first().items():
            n = int(root)
            if isinstance(lab, str):
                out[n] = f"{n}: {lab}"
            elif pick.get("mode") is not None and pd.notna(pick.get("mode")) and n == int(pick["mode"]):
                m = pick.get("mechanism_what")
                out[n] = f"{n}: {_short(m)}" if isinstance(m, str) else f"{n} (unlabelled)"
            else:
                out[n] = f"{n} (unlabelled)"
        return out

    return names


#: the glue (explore.js): filter the rows, restyle the figure, fill and sort the table, show a loading's V-g
GLUE = (Path(__file__).parent / "explore.js").read_text(encoding="utf-8")
