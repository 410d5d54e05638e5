"""The clearance report: reports/NAME/report.html, one self-contained page.

:func:`write_report` reads the tables of a finished ``sweep run`` (run.json,
frequencies.parquet, configurations.parquet, audit.parquet when the run had
an audit, violations.parquet, the flutter tables with ``[flutter]``) and writes
one HTML file: the summary (sweep.report.summary), the interactive views
(sweep.report.explore, Plotly's JavaScript embedded once), and the detailed
sections with their figures (PNG, base64), CSS inline, nothing fetched.  It judges
nothing and never opens the database: the run's judge stage
(:mod:`sweep.runner.judge`) evaluated the ``[[checks]]`` and the flutter clearance,
and run.json (:class:`sweep.records.RunRecord`) holds their verdicts and the clean
aircraft's modes.
The frequency table is read one case at a time (five columns, the
configuration IDs dictionary-encoded) and everything on the page is an
aggregate or a seeded sample.  A partitioned run (above ``[run] partition_above``,
10^6 configuration-cases by default) is never read whole: :mod:`sweep.report.digest`
streams each table once and the sections are drawn from its aggregates and from the
rows of the loadings the page shows (docs/report.md, "Size").
docs/report.md explains how to read each section.
"""

from __future__ import annotations

import base64
import html
import io
import re
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sweep import __version__
from sweep.errors import InputError
from sweep.records import CheckVerdict, RecordError, RunRecord
from sweep.report.digest import digest, is_large

__all__ = ["write_report", "key_modes"]

SEED = 20240601  # the samples drawn for the figures
SCATTER = 3000  # loadings per case in the frequency-mass figure
STRIP = 250  # points per mode in the spread figure
SHOWN = 40  # violation rows per check on the page
TOP = 10  # audit rows per table
_E = html.escape


# ------------------------------------------------------------------ inputs
def _need(path: Path, cfg) -> Path:
    if not path.exists():
        raise InputError(f"not found: run `sweep run {cfg.path}` first", file=str(path))
    return path


def _read_case(path: Path, case: str) -> pd.DataFrame:
    """Labelled rows of one case (:func:`sweep.io.results.read_labelled`)."""
    from sweep.io.results import read_labelled

    return read_labelled(path, case)


def _verify_datasets(out: Path, info: RunRecord) -> None:
    """Every partitioned table of the run (a folder, sweep.io.dataset) checked against its
    manifest, and the manifest against run.json's SHA-256, before the page reads it."""
    from sweep.io.dataset import is_dataset, verify

    for name, entry in info.tables.items():
        if is_dataset(out / name):
            verify(out / name, entry.sha256)


def _read_run(path: Path, cfg) -> RunRecord:
    """run.json as its record; one line naming the file when it is not one (an older sweep's)."""
    try:
        return RunRecord.from_json(path.read_text())
    except RecordError as exc:
        raise InputError(
            f"not the record of a finished run of this sweep version ({exc}): run `sweep run {cfg.path}` again",
            file=str(path),
        ) from None


def key_modes(clean: pd.DataFrame, checks, case: str, n: int = 3) -> list:
    """The modes followed in the mass and station figures: those the checks
    name, then the lowest elastic ones, at least ``n`` (at most n + 2)."""
    elastic = clean.loc[~clean["rigid"], "label"].tolist()
    named = []
    for c in checks:
        if c.applies(case):
            named += list(c.labels())
    keys = [lab for lab in dict.fromkeys(named) if lab in elastic][: n + 2]
    keys += [lab for lab in elastic if lab not in keys][: max(0, n - len(keys))]
    return sorted(keys, key=elastic.index)


# ------------------------------------------------------------------ figures
def _figure(draw, width, height, name, saved: dict) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    draw(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=96)
    saved[name] = buf.getvalue()
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _img(b64: str, alt: str, caption: str) -> str:
    return (
        f'<figure><img src="data:image/png;base64,{b64}" alt="{_E(alt)}">'
        f"<figcaption>{_E(caption)}</figcaption></figure>"
    )


def _draw_spread(data: dict, clean_hz: pd.Series, labels: list, case: str, rng):
    def draw(fig):
        ax = fig.subplots()
        pos = np.arange(len(labels))[::-1]
        ax.boxplot(
            [data[lab] for lab in labels],
            positions=pos,
            orientation="horizontal",
            whis=(0, 100),
            widths=0.6,
            showfliers=False,
            medianprops={"color": "#c0392b"},
            boxprops={"color": "#2c3e50"},
        )
        for y, lab in zip(pos, labels):
            d = data[lab]
            pick = d if len(d) <= STRIP else rng.choice(d, STRIP, replace=False)
            ax.scatter(pick, y + rng.uniform(-0.22, 0.22, len(pick)), s=3, color="#34495e", alpha=0.3, lw=0)
        ax.scatter(
            clean_hz[labels].to_numpy(), pos, marker="D", s=22, color="#e67e22", zorder=3, label="clean aircraft"
        )
        ax.set_yticks(pos, labels, fontsize=8)
        ax.set_xlabel("frequency [Hz]")
        ax.set_title(
            f"{case}: frequency of each aircraft mode over the loadings (box: quartiles, red: median, whiskers: min "
            "to max)",
            fontsize=9,
        )
        ax.grid(axis="x", alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)

    return draw


def _draw_mass(wide: pd.DataFrame, mass: np.ndarray, clean_hz: pd.Series, keys: list, case: str):
    def draw(fig):
        ax = fig.subplots()
        for i, lab in enumerate(keys):
            ok = wide[lab].notna().to_numpy()
            ax.scatter(mass[ok], wide[lab].to_numpy()[ok], s=5, alpha=0.45, lw=0, color=f"C{i}", label=lab)
            ax.scatter([0.0], [clean_hz[lab]], marker="D", s=30, color=f"C{i}", edgecolor="k", zorder=3)
        ax.set_xlabel("total store mass [kg]")
        ax.set_ylabel("frequency [Hz]")
        ax.set_title(
            f"{case}: key modes against total store mass ({len(wide)} loadings; diamonds: clean aircraft)", fontsize=9
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, markerscale=3)

    return draw


# ------------------------------------------------------------------ HTML
def _table(headers, rows, cls="") -> str:
    def cell(v):
        text = v if isinstance(v, _Raw) else _E(str(v))
        return (
            f'<td class="num">{text}</td>'
            if isinstance(v, (int, float, np.number)) or _isnum(v)
            else f"<td>{text}</td>"
        )

    head = "".join(f"<th>{_E(str(h))}</th>" for h in headers)
    body = "".join("<tr>" + "".join(cell(v) for v in r) + "</tr>" for r in rows)
    attr = f' class="{cls}"' if cls else ""
    return f"<table{attr}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


class _Raw(str):
    """A cell already in HTML."""


_NUM = re.compile(r"^[-+]?[\d.]+( [A-Za-z%]+)?( \([^)]*\))?$")


def _isnum(v) -> bool:
    return bool(_NUM.match(str(v)))


def _f(x, fmt=".2f", none="-") -> str:
    return none if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, fmt)


CSS = """
body{font:14px/1.4 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#1d2a35;
max-width:1360px;margin:0 auto;padding:.6em 1.4em 4em}
h1{font-size:1.45em;margin:.2em 0}h2{border-bottom:2px solid #2c3e50;padding-bottom:.15em;margin-top:1.6em}
h3{margin:1em 0 .3em;font-size:1.02em}.sub{margin:.1em 0 .5em;color:#556;font-size:.86em}
nav{background:#f3f6f9;padding:.45em 1em;border-radius:6px;margin:.6em 0;font-size:.9em}nav a{margin-right:1.1em}
table{border-collapse:collapse;margin:.4em 0 1em;font-size:.86em}
th,td{padding:.2em .55em;border-bottom:1px solid #dde3e8;vertical-align:top;text-align:left}
th{background:#2c3e50;color:#fff;font-weight:600}tbody tr:nth-child(even){background:#f6f8fa}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.side{display:flex;gap:2em;flex-wrap:wrap}.load{font-size:.82em;color:#445}code{font-size:.92em}
.bad{color:#b03a2e;font-weight:600}.good{color:#1e8449;font-weight:600}
.note{background:#fff6e0;border-left:4px solid #e6a400;padding:.5em 1em}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #dde3e8}figcaption{font-size:.85em;color:#556}
details>summary{cursor:pointer;color:#2c5d8a;margin:.3em 0}
.summary{display:grid;grid-template-columns:1.15fr 1fr;gap:1.4em;background:#fafbfc;border:1px solid #dde3e8;
border-radius:8px;padding:.5em 1.1em}.summary h3{margin-top:.6em}
.verdict{font-size:1.35em;margin:.3em 0}.crit{margin:.1em 0 .4em;font-size:.88em;color:#445}
table.tight{font-size:.8em;margin:.2em 0 .5em}table.tight td,table.tight th{padding:.12em .45em}
table.prov th{background:#eef2f5;color:#1d2a35}ul.what{margin:.2em 0;padding-left:1.2em;font-size:.88em}
.filters{display:flex;flex-wrap:wrap;gap:.25em 1.2em;font-size:.82em}
.chips{display:flex;flex-wrap:wrap;align-items:center;gap:.2em}.chipname{font-weight:600;margin-right:.2em}
.chip{border:1px solid #9fb1c1;background:#fff;border-radius:12px;padding:.1em .6em;cursor:pointer;font:inherit}
.chip.on{background:#2c3e50;color:#fff;border-color:#2c3e50}.count{font-size:.88em;margin:.5em 0}
#match-count{font-weight:600}.explore{display:grid;grid-template-columns:1fr 1fr;gap:1em}
.tablewrap{max-height:460px;overflow:auto;border:1px solid #dde3e8}.tablewrap table{margin:0;width:100%}
#loadings th{position:sticky;top:0;cursor:pointer}#loadings tbody tr{cursor:pointer}
#loadings tbody tr:hover{background:#e8f0f8}.tablebar{margin:.4em 0;font-size:.88em}
"""


class _Page:
    """What the sections share: the loadings table and the figures."""

    def __init__(self, conf: pd.DataFrame, stations: list, figures: dict):
        self.conf, self.stations, self.saved = conf, stations, figures
        self.rng = np.random.default_rng(SEED)

    def loading(self, cid) -> str:
        if cid not in self.conf.index:
            return "(not in configurations.parquet)"
        r = self.conf.loc[cid]
        text = ", ".join(f"{s} {r[s]}" for s in self.stations if r[s] != "empty") or "clean"
        return f"{text} ({r['total_store_mass_kg']:.0f} kg)"

    def where(self, cid) -> _Raw:
        return _Raw(f'<code>{_E(str(cid))}</code><br><span class="load">{_E(self.loading(cid))}</span>')


def _case(
    page: _Page,
    cfg,
    case: str,
    clean: pd.DataFrame,
    long: pd.DataFrame,
    sec: dict,
    modes: pd.DataFrame | None = None,
    solved: int | None = None,
) -> None:
    """The clean, spread, mass and station sections of one case.  A large run
    (:mod:`sweep.report.digest`) gives ``modes``, per label its count, min, max and the
    loadings at the two over every loading, and ``solved``; ``long`` is then the labelled
    rows of the loadings the page shows, which the medians and the figures are of."""
    conf, stations = page.conf, page.stations
    shown = long["config_id"].nunique()
    solved = shown if solved is None else solved
    sec["clean"].append(
        f"<div><h3>{_E(case)}</h3>"
        + _table(
            ["mode", "label", "frequency [Hz]"],
            [(m, lab, "rigid body" if r else _f(f)) for m, lab, f, r in clean.itertuples(index=False)],
        )
        + "</div>"
    )
    elastic_all = clean.loc[~clean["rigid"], "label"].tolist()
    present = set(long["label"].unique()) | (set() if modes is None else set(modes.index))
    elastic = [lab for lab in elastic_all if lab in present]
    if not elastic:
        msg = (
            f'<h3>{_E(case)}</h3><p class="note">No elastic aircraft mode was tracked in any loading of this case.</p>'
        )
        for k in ("spread", "mass", "station"):
            sec[k].append(msg)
        return
    g = long.groupby("label", observed=True)
    st = g["frequency_hz"].agg(["count", "min", "median", "max"]).join(g["label_mac"].median().rename("mac"))
    ext = {
        k: long.loc[getattr(g["frequency_hz"], k)(), ["label", "config_id"]].set_index("label")["config_id"]
        for k in ("idxmin", "idxmax")
    }
    if modes is not None:  # every loading's count and extremes; the medians are of the shown ones
        st = st.reindex(modes.index)
        st["count"], st["min"], st["max"] = modes["count"], modes["min"], modes["max"]
        ext = {"idxmin": modes["argmin"], "idxmax": modes["argmax"]}
    cf = clean.set_index("label")["frequency_hz"]
    rows = [
        (
            lab,
            _f(cf[lab]),
            f"{st.at[lab, 'count']} of {solved}",
            _f(st.at[lab, "mac"], ".2f"),
            _f(st.at[lab, "min"]),
            _f(st.at[lab, "median"]),
            _f(st.at[lab, "max"]),
            _f(100 * (st.at[lab, "min"] / cf[lab] - 1), "+.1f"),
            _f(100 * (st.at[lab, "max"] / cf[lab] - 1), "+.1f"),
            page.where(ext["idxmin"][lab]),
            page.where(ext["idxmax"][lab]),
        )
        for lab in elastic
    ]
    data = {lab: d.to_numpy() for lab, d in g["frequency_hz"] if lab in cf.index}
    of = ""
    if modes is not None:  # the shown loadings' frequencies with every loading's extremes (the whiskers)
        ext_hz = {lab: np.array([modes.at[lab, "min"], modes.at[lab, "max"]]) for lab in elastic}
        data = {lab: np.append(data.get(lab, np.zeros(0)), ext_hz[lab]) for lab in elastic}
        of = f" Boxes, medians and MAC: the {shown:,} loadings shown on this page; whiskers: every loading."
    b64 = _figure(
        _draw_spread(data, cf, elastic, case, page.rng),
        10.5,
        1.2 + 0.3 * len(elastic),
        f"frequency-spread-{case}",
        page.saved,
    )
    sec["spread"].append(
        f"<h3>{_E(case)}</h3>"
        + _img(
            b64,
            f"frequency spread, {case}",
            f"{case}: one row per aircraft mode (clean label, tracked by mass-weighted MAC); "
            f"grey dots: up to {STRIP} loadings drawn at random (seed {SEED}); orange diamond: the clean aircraft.{of}",
        )
        + _table(
            [
                "mode",
                "clean [Hz]",
                "tracked in (loadings)",
                "median label MAC",
                "min [Hz]",
                "median [Hz]",
                "max [Hz]",
                "min vs clean [%]",
                "max vs clean [%]",
                "lowest at",
                "highest at",
            ],
            rows,
            "wide",
        )
    )

    keys = key_modes(clean, cfg.checks, case)
    sub = long[long["label"].isin(keys)]
    wide = pd.DataFrame(
        {"config_id": sub["config_id"].astype(str), "label": sub["label"].astype(str), "f": sub["frequency_hz"]}
    )
    wide = wide.pivot(index="config_id", columns="label", values="f").reindex(columns=keys)
    pick = wide if len(wide) <= SCATTER else wide.iloc[np.sort(page.rng.choice(len(wide), SCATTER, replace=False))]
    b64 = _figure(
        _draw_mass(pick, conf.loc[pick.index, "total_store_mass_kg"].to_numpy(), cf, keys, case),
        9,
        4.8,
        f"frequency-mass-{case}",
        page.saved,
    )
    sec["mass"].append(
        _img(
            b64,
            f"frequency against store mass, {case}",
            f"{case}: {len(pick)} of {len(wide)} loadings (seeded sample); diamonds at 0 kg: the clean aircraft.",
        )
    )
    joined = wide.join(conf[stations])
    out = []
    for s in stations:
        grp = joined.groupby(s, observed=True)
        med, n = grp[keys].median(), grp.size()
        base = med.loc["empty"] if "empty" in med.index else None
        for store in med.index:
            cells = [
                _f(med.at[store, k])
                + (
                    ""
                    if base is None or store == "empty"
                    else f" ({_f(100 * (med.at[store, k] / base[k] - 1), '+.1f')} %)"
                )
                for k in keys
            ]
            out.append([s, store, int(n[store])] + cells)
    sec["station"].append(
        f"<h3>{_E(case)}</h3>"
        + ("" if modes is None else f'<p class="note">Over the {len(wide):,} loadings shown on this page.</p>')
        + _table(["station", "store", "loadings"] + [f"{k}: median [Hz] (vs station empty)" for k in keys], out)
    )


def _checks_html(
    page: _Page, cfg, allv: pd.DataFrame, stats: tuple[CheckVerdict, ...], path: Path, streamed: bool = False
) -> str:
    """The checks' verdicts and each one's worst violations.  ``streamed``: ``allv`` holds
    only the worst rows of each check (a large run); the counts are run.json's."""
    rows = []
    for c in cfg.checks:
        mine = [x for x in stats if x.check == c.name]
        for s in mine:
            verdict = _Raw(
                f'<span class="{"good" if s.met else "bad"}">{"met" if s.met else "VIOLATED"}</span>'
                if s.judged
                else '<span class="bad">not judged: mode never tracked (check the label)</span>'
            )
            nj = f"{s.not_judged} (label absent)" + (f" + {s.failed} failed" if s.failed else "")
            unit = "" if s.unit == "1" else f" {s.unit}"
            worst = "-" if s.worst_margin is None else _f(s.worst_margin, ".3f") + unit
            rows.append([c.name, s.criterion, s.case, s.judged, nj, s.violations, s.loadings, worst, verdict])
        if not mine:
            rows.append([c.name, c.criterion(), ", ".join(c.cases or ()), 0, "case not in this run", 0, 0, "-", "-"])
    total = sum(x.violations for x in stats) if streamed else len(allv)
    html_ = (
        f"<p>{total} violation(s) in all, every one in <code>{_E(str(path))}</code>. A loading in which a check's "
        "mode was not "
        f"tracked is not judged; the margin is negative by as much as the limit is missed.</p>"
        + _table(
            [
                "check",
                "criterion",
                "case",
                "judged (loadings)",
                "not judged",
                "violations",
                "loadings violating",
                "worst margin",
                "verdict",
            ],
            rows,
        )
    )
    for c in cfg.checks:
        v = allv[allv["check"] == c.name]
        if not len(v):
            continue
        u = "ratio" if c.unit == "1" else c.unit
        shown = v.sort_values(["margin", "case", "config_id"], kind="stable").head(SHOWN)
        r = [
            (
                x.case,
                page.where(x.config_id),
                x.label,
                _f(x.frequency_hz),
                x.reference_label if isinstance(x.reference_label, str) else "-",
                _f(x.reference_frequency_hz),
                _f(x.value, ".3f"),
                _f(x.limit, ".3f"),
                _f(x.margin, ".3f"),
            )
            for x in shown.itertuples()
        ]
        count = sum(x.violations for x in stats if x.check == c.name) if streamed else len(v)
        html_ += f"<h3>{_E(c.name)}: {count} violation(s), the {len(shown)} worst shown</h3>" + _table(
            [
                "case",
                "loading",
                "mode",
                "f [Hz]",
                "reference",
                "f ref [Hz]",
                f"value [{u}]",
                f"limit [{u}]",
                f"margin [{u}]",
            ],
            r,
            "wide",
        )
    return html_


def _audit_html(page: _Page, a: pd.DataFrame | None, info: RunRecord) -> str:
    if a is None:
        return '<p class="note">No audit in this run (audit.sample = 0, or no FE matrices in the database).</p>'
    au = info.audit
    ok = au.passed
    text = (
        f"<p>{au.configurations} configuration-cases were solved directly (full-size eigensolution) and "
        "compared mode by mode. "
        f"Largest |frequency error| {_f(au.worst_frequency_error_percent, '.4f')} % against the tolerance "
        f"{au.tolerance_percent} %: "
        f'<span class="{"good" if ok else "bad"}">{"passed" if ok else "FAILED"}</span>; largest |generalized-mass '
        "error| "
        f"{_f(au.worst_generalized_mass_error_percent, '.3f')} % "
        + (
            f"against the tolerance {au.mass_tolerance_percent} %"
            if au.mass_tolerance_percent is not None
            else "(no tolerance: <code>[audit] mass_tolerance_percent</code> is not set, so it is not judged)"
        )
        + ".</p>"
    )
    cols = [
        "case",
        "loading",
        "reason",
        "mode",
        "label",
        "coupled [Hz]",
        "direct [Hz]",
        "freq. error [%]",
        "gen. mass [kg]",
        "direct gen. mass [kg]",
        "gen. mass error [%]",
        "MAC",
    ]

    def rows(d):
        return [
            (
                r.case,
                page.where(r.config_id),
                r.reason,
                r.mode,
                r.label if isinstance(r.label, str) else "-",
                _f(r.frequency_hz, ".3f"),
                _f(r.direct_frequency_hz, ".3f"),
                _f(r.frequency_error_percent, "+.4f"),
                _f(r.generalized_mass, ".2f"),
                _f(r.direct_generalized_mass, ".2f"),
                _f(r.generalized_mass_error_percent, "+.3f"),
                _f(r.mac, ".4f"),
            )
            for r in d.itertuples()
        ]

    wf = a.loc[a["frequency_error_percent"].abs().sort_values(ascending=False, kind="stable").index[:TOP]]
    m = a.dropna(subset=["generalized_mass_error_percent"])
    wm = m.loc[m["generalized_mass_error_percent"].abs().sort_values(ascending=False, kind="stable").index[:TOP]]
    return (
        text + f"<h3>Largest frequency errors (Karpel Eq. 24; tolerance {au.tolerance_percent} %)</h3>"
        f"{_table(cols, rows(wf), 'wide')}"
        "<h3>Largest generalized-mass errors (Eq. 25; rigid-body modes have none; tolerance "
        f"{_f(au.mass_tolerance_percent, 'g', 'none set')}"
        f"{'' if au.mass_tolerance_percent is None else ' %'})</h3>{_table(cols, rows(wm), 'wide')}"
    )


def _mach_text(mach) -> str:
    """'Mach 0.8', or 'matched Mach' for an envelope altitude (M = V / a(h))."""
    return "matched Mach" if mach is None else f"Mach {mach:g}"


def _share(fraction) -> str:
    if fraction is None or float(fraction) >= 1.0:
        return "every loading"
    return f"{100 * float(fraction):.3g} % of the loadings ([flutter] fraction {float(fraction):g})"


def _rigid_text(n_modes, rigid: int) -> str:
    """'10 coupled modes, 3 of them rigid-body' or '..., no rigid-body mode (the model is constrained)'."""
    if rigid <= 0:
        return f"{n_modes} coupled modes, no rigid-body mode (the model is constrained)"
    return f"{n_modes} coupled modes, {rigid} of them rigid-body"


def _mode_text(mode, mech) -> str:
    """The unstable mode: what flutters in words, else its number."""
    if isinstance(mech, str):
        return mech
    return "-" if mode is None or pd.isna(mode) else f"mode {int(mode)} (unlabelled)"


def _flutter_html(
    page: _Page, out: Path, info: RunRecord, f: pd.DataFrame | None, rigid: int, streamed: bool = False
) -> str:
    """The flutter section: what was solved, the lowest flutter speeds, and the flutter
    audit against the direct solution.  ``f`` carries ``mechanism_text``.  ``streamed``: ``f``
    holds the rows of the shown loadings and of the lowest flutter speeds (a large run); the
    counts are run.json's, over every row."""
    fl = info.flutter
    if f is None or fl is None:
        return (
            '<p class="note">No flutter in this run: add a <code>[flutter]</code> table to the config '
            "(and <code>[aero]</code> to the database recipe); see docs/config.md.</p>"
        )
    vmin, vmax = fl.speed_min_m_s, fl.speed_max_m_s
    found = f.dropna(subset=["flutter_speed_m_s"])
    conds = ", ".join(f"{c.name} ({_mach_text(c.mach)}, {_f(c.density_kg_m3, '.4g')} kg/m^3)" for c in fl.conditions)
    text = (
        f"<p>{len(f):,} loading-case-conditions solved for flutter by coupling (Q_c = X_A<sup>T</sup> Q_FM X_A from "
        f"the database's aerodynamics; the p-k method, every loading and condition of a batch solved together) for "
        f"{_share(fl.fraction)}, at the flight conditions {_E(conds)}, true airspeeds "
        f"{_f(vmin, '.0f')}-{_f(vmax, '.0f')} m/s, {_rigid_text(fl.modes, min(rigid, fl.modes))}; "
        f"store aerodynamics neglected. {len(found):,} have a crossing in the range"
    )
    nc = int(f["cleared"].eq(False).sum())
    if streamed:  # run.json's counts, over every row
        text = text.replace(f"{len(f):,} loading-case-conditions", f"{fl.rows:,} loading-case-conditions", 1)
        text = text.replace(f"{len(found):,} have a crossing", f"{fl.with_crossing:,} have a crossing", 1)
        nc = fl.not_cleared
    if f["cleared"].notna().any():
        text += (
            f'; {nc:,} are <span class="{"bad" if nc else "good"}">not cleared</span> '
            "(flutter below the condition's clearance speed)"
        )
    failed = fl.failed if streamed else int((f["status"] != "ok").sum())
    text += "." + (f' <span class="bad">{failed} failed</span> (see the status column).' if failed else "") + "</p>"
    if f.empty:
        return text
    low = found.sort_values(["flutter_speed_m_s", "case", "condition", "config_id"], kind="stable").head(TOP)
    rows = [
        (
            str(r.case),
            str(r.condition),
            page.where(r.config_id),
            _f(r.flutter_speed_m_s, ".1f"),
            _f(r.flutter_frequency_hz, ".2f"),
            _f(r.flutter_k, ".3f"),
            _mode_text(r.mode, r.mechanism_text),
            str(r.crossing),
            _f(r.margin_percent, "+.1f"),
            "-" if pd.isna(r.cleared) else ("yes" if r.cleared else "NO"),
        )
        for r in low.itertuples()
    ]
    html_ = (
        text
        + f"<h3>The {len(low)} lowest flutter speeds</h3>"
        + _table(
            [
                "case",
                "condition",
                "loading",
                "flutter speed [m/s]",
                "frequency [Hz]",
                "k",
                "what flutters",
                "crossing",
                "margin [%]",
                "cleared",
            ],
            rows,
            "wide",
        )
    )
    return html_ + _flutter_audit_html(page, out, info)


def _flutter_audit_html(page: _Page, out: Path, info: RunRecord) -> str:
    """The flutter audit: its verdict against its tolerance and the largest errors (rows
    without an error, no crossing in one solution or both, are counted, not listed)."""
    path = out / "flutter_audit.parquet"
    fa = info.flutter_audit
    if not path.exists() or fa is None:
        return ""
    a = pd.read_parquet(path)
    ok = fa.passed
    if a.empty and fa.notes:  # nothing solved directly (e.g. a 'modes' aircraft: no K and M): say why
        return (
            "<h3>Flutter audit against the direct solution</h3>"
            '<p class="note">Not run: ' + "; ".join(_E(str(n)) for n in fa.notes) + ".</p>"
        )
    html_ = (
        "<h3>Flutter audit against the direct solution</h3>"
        f"<p>{len(a)} audited loading-case-conditions solved directly: the full-size FE modes of the loading, a fresh "
        "GAF of them and the per-loading p-k loop. Largest |flutter-speed error| "
        f"{_f(fa.worst_error_percent, '.4f')} % "
        f"against the tolerance {fa.tolerance_percent} %: "
        f'<span class="{"good" if ok else "bad"}">{"passed" if ok else "FAILED"}</span>'
        + (f" ({_E(str(fa.failure))})" if fa.failure else "")
        + "."
    )
    if a.empty:
        return html_ + "</p>"
    err = a.dropna(subset=["error_percent"])
    html_ += f" {len(a) - len(err)} of them have no error: no crossing in the speed range in one solution or both.</p>"
    worst = err.loc[err["error_percent"].abs().sort_values(ascending=False, kind="stable").index[:TOP]]
    rows = [
        (
            r.case,
            r.condition,
            page.where(r.config_id),
            r.reason,
            _f(r.flutter_speed_m_s, ".2f"),
            _f(r.direct_flutter_speed_m_s, ".2f"),
            _f(r.error_percent, "+.4f"),
            "-" if pd.isna(r.mode) else int(r.mode),
            "-" if pd.isna(r.direct_mode) else int(r.direct_mode),
            r.status,
        )
        for r in worst.itertuples()
    ]
    return (
        html_
        + f"<p>The {len(worst)} largest |errors| (tolerance {fa.tolerance_percent} %):</p>"
        + _table(
            [
                "case",
                "condition",
                "loading",
                "reason",
                "run [m/s]",
                "direct [m/s]",
                "error [%]",
                "mode",
                "direct mode",
                "status",
            ],
            rows,
            "wide",
        )
    )


def _clearance_html(
    page: _Page, info: RunRecord, f: pd.DataFrame | None, clear: pd.DataFrame | None, nviol: int, dg=None
) -> str:
    """The clearance section: the verdict per loading (cleared only when cleared in every
    case and at every condition), the conditions, the least-cleared loadings and flutter by
    station store.  ``clear`` carries ``mechanism_text`` (of its critical row).  ``dg``: a
    large run's :class:`~sweep.report.digest.Digest`, whose aggregates are over every loading
    (``f`` and ``clear`` then hold the shown loadings only)."""
    if f is None or clear is None or info.flutter is None:
        return '<p class="note">No flutter in this run, hence no clearance: add a <code>[flutter]</code> table.</p>'
    n = len(clear)
    yes, no, unk = (
        int(clear["cleared"].eq(True).sum()),
        int(clear["cleared"].eq(False).sum()),
        int(clear["cleared"].isna().sum()),
    )
    ncase, ncond = f["case"].nunique(), f["condition"].nunique()
    if dg is not None:
        n, yes, no = dg.loadings, info.flutter.loadings_cleared, info.flutter.loadings_not_cleared
        unk, ncase, ncond = n - yes - no, len(info.cases), len(dg.conditions)
    text = (
        f"<p>{n:,} loadings solved for flutter in {ncase} case(s) at {ncond} flight "
        f"condition(s). A loading is cleared only when no root goes unstable below the clearance speed in any case "
        f'at any condition: <span class="good">{yes:,} cleared</span>, '
        f'<span class="{"bad" if no else "good"}">{no:,} not cleared</span>'
        + (f", {unk:,} without a verdict (a failed solution, or no clearance speed)" if unk else "")
        + ". Its margin is the smallest over its cases and conditions, "
        "(V<sub>f</sub> / V<sub>clearance</sub> - 1) x 100, "
        f"and its critical case, condition and mode are those of that smallest margin. {nviol:,} flutter "
        "violation(s), one per (loading, case, condition) not cleared, are in <code>violations.parquet</code> beside "
        "the placement checks.</p>"
    )
    crow = []
    agg = None if dg is None else dg.conditions.set_index("condition")
    for c in info.flutter.conditions:
        alt = "-" if c.altitude_m is None else f"{c.altitude_m:.0f}"
        if agg is not None:
            a = agg.loc[c.name] if c.name in agg.index else None
            hit_v = None if a is None or not np.isfinite(a["v_min"]) else float(a["v_min"])
            crow.append(
                (
                    c.name,
                    _f(c.mach, "g"),
                    _f(c.density_kg_m3, ".4f"),
                    alt,
                    _f(c.clearance_speed_m_s, ".1f"),
                    0 if a is None else int(a["rows"]),
                    0 if a is None else int(a["hit"]),
                    0 if a is None else int(a["not_cleared"]),
                    "-" if hit_v is None else _f(hit_v, ".1f"),
                    "-" if hit_v is None or a is None else page.where(a["at"]),
                )
            )
            continue
        g = f[f["condition"].astype(str) == c.name]
        hit = g.dropna(subset=["flutter_speed_m_s"])
        lo = hit.loc[hit["flutter_speed_m_s"].idxmin()] if len(hit) else None
        crow.append(
            (
                c.name,
                _f(c.mach, "g"),
                _f(c.density_kg_m3, ".4f"),
                alt,
                _f(c.clearance_speed_m_s, ".1f"),
                len(g),
                len(hit),
                int(g["cleared"].eq(False).sum()),
                "-" if lo is None else _f(lo["flutter_speed_m_s"], ".1f"),
                "-" if lo is None else page.where(lo["config_id"]),
            )
        )
    html_ = text + _table(
        [
            "condition",
            "Mach",
            "density [kg/m^3]",
            "altitude [m]",
            "clearance speed [m/s]",
            "loading-cases",
            "with a crossing",
            "not cleared",
            "lowest flutter speed [m/s]",
            "at",
        ],
        crow,
    )
    worst = clear.head(SHOWN // 2)
    verdict = {True: _Raw('<span class="good">yes</span>'), False: _Raw('<span class="bad">NO</span>')}
    rows = [
        (
            page.where(r.config_id),
            verdict.get(r.cleared, "-") if not pd.isna(r.cleared) else "-",
            _f(r.margin_percent, "+.1f"),
            _f(r.flutter_speed_m_s, ".1f"),
            _f(r.flutter_frequency_hz, ".2f"),
            r.critical_case if isinstance(r.critical_case, str) else "-",
            r.critical_condition if isinstance(r.critical_condition, str) else "-",
            _mode_text(r.critical_mode, r.mechanism_text),
            r.crossing if isinstance(r.crossing, str) else "-",
        )
        for r in worst.itertuples()
    ]
    html_ += f"<h3>The {len(worst)} least-cleared loadings (smallest margin first)</h3>" + _table(
        [
            "loading",
            "cleared",
            "margin [%]",
            "flutter speed [m/s]",
            "frequency [Hz]",
            "critical case",
            "critical condition",
            "what flutters",
            "crossing",
        ],
        rows,
        "wide",
    )
    srow = []
    if dg is not None:  # over every loading (sweep.report.digest: medians from 0.05 % bins)
        for r in dg.stations.itertuples():
            srow.append(
                (
                    r.station,
                    r.store,
                    r.loadings,
                    r.not_cleared,
                    _f(r.v_min if np.isfinite(r.v_min) else None, ".1f"),
                    _f(r.margin_median if np.isfinite(r.margin_median) else None, "+.1f"),
                    _f(r.margin_min if np.isfinite(r.margin_min) else None, "+.1f"),
                )
            )
    joined = clear.set_index("config_id").join(page.conf[page.stations]) if dg is None else clear.iloc[:0]
    for s_ in page.stations if dg is None else ():
        for store, g in joined.groupby(s_, observed=True):
            srow.append(
                (
                    s_,
                    store,
                    len(g),
                    int(g["cleared"].eq(False).sum()),
                    _f(g["flutter_speed_m_s"].min(), ".1f"),
                    _f(g["margin_percent"].median(), "+.1f"),
                    _f(g["margin_percent"].min(), "+.1f"),
                )
            )
    html_ += (
        "<h3>Flutter by station store</h3><p>Over the loadings that carry the store on that station (every other "
        "station as enumerated): how many are not cleared, the lowest flutter speed, and the median and smallest "
        "margin.</p>"
        + _table(
            [
                "station",
                "store",
                "loadings",
                "not cleared",
                "lowest flutter speed [m/s]",
                "median margin [%]",
                "smallest margin [%]",
            ],
            srow,
        )
    )
    return html_


def _flutter_tables(out: Path) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    """flutter.parquet and clearance.parquet (the run's judge stage wrote it); (None, None)
    without flutter."""
    fpath, cpath = out / "flutter.parquet", out / "clearance.parquet"
    if not fpath.exists() or not cpath.exists():
        return None, None
    return pd.read_parquet(fpath), pd.read_parquet(cpath)


def _flutter_violations(path: Path) -> int:
    """The rows of violations.parquet of type flutter, counted one row group at a time."""
    from sweep.io.dataset import parquet_file

    n = 0
    for b in parquet_file(path).iter_batches(batch_size=65_536, columns=["type"]):
        n += int((b.column(0).to_pandas().astype(str) == "flutter").sum())
    return n


def _atomic_write(path: Path, text: str) -> None:
    from sweep.io.atomic import write_text

    write_text(path, text)


def station_columns(path: Path) -> list[str]:
    """The station columns of configurations.parquet: its dictionary-encoded columns (a
    store name or ``empty`` per loading), in file order; ``mirror_of``, ``status`` and the
    numbers are not stations."""
    import pyarrow as pa

    from sweep.io.dataset import read_schema

    schema = read_schema(path)
    return [n for n in schema.names if pa.types.is_dictionary(schema.field(n).type)]


def _modes_for(fpath: Path, rows: pd.DataFrame) -> pd.DataFrame | None:
    """frequencies.parquet's candidate, candidate_mac, store_energy_fraction and station_max
    for the loadings of ``rows`` (read for those loadings only)."""
    from sweep.io.dataset import read_matching, read_schema

    cols = ["config_id", "case", "mode", "candidate", "candidate_mac", "store_energy_fraction", "station_max"]
    if not set(cols) <= set(read_schema(fpath).names) or rows.empty:
        return None
    m = read_matching(fpath, "config_id", set(rows["config_id"].astype(str)), cols)
    m = m.astype({"config_id": str, "case": str, "candidate": object, "station_max": object})
    m["mode"] = m["mode"].astype(float)
    return m


def _criterion(bnd: pd.DataFrame | None) -> str | None:
    """The clearance criterion in words, from boundary.parquet's criterion and required damping."""
    if bnd is None or bnd.empty:
        return None
    name = str(bnd["criterion"].astype(str).iloc[0])
    damp = bnd["damping_required"].dropna() if "damping_required" in bnd else pd.Series(dtype=float)
    return (
        f"{name}: at every envelope altitude the matched flutter speed (EAS) at least V_req, the limit speed V_L "
        "enlarged by the criterion's margin"
        + (f", and damping g at least {float(damp.iloc[0]):g} for every critical mode up to V_L" if len(damp) else "")
        + "; at the fixed conditions the flutter speed at least the clearance speed"
    )


def _plural(n: int, word: str) -> str:
    return f"{n:,} {word}" + ("" if n == 1 else "s")


def _with_mechanisms(fpath: Path, fl: pd.DataFrame, clear: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """flutter.parquet's rows and clearance's with ``mechanism_text`` and ``mechanism_what``:
    what flutters, in words (:func:`sweep.report.explore.mechanisms`), for the rows the page
    embeds and each loading's critical row (the summary groups those of the loadings not
    cleared), not for every row of a large sweep."""
    from sweep.report.explore import embedded, mechanisms

    fl = fl.assign(
        config_id=fl["config_id"].astype(str), case=fl["case"].astype(str), condition=fl["condition"].astype(str)
    )
    crit = pd.MultiIndex.from_arrays(
        [clear["config_id"].astype(str)]
        + [
            clear[c].astype(object).where(clear[c].notna(), "").astype(str)
            for c in ("critical_case", "critical_condition")
        ]
    )
    keys = pd.MultiIndex.from_frame(fl[["config_id", "case", "condition"]])
    need = fl["config_id"].isin(set(embedded(clear)[0])).to_numpy() | keys.isin(crit)
    sub = fl[need & fl["flutter_speed_m_s"].notna().to_numpy()]
    words = "mechanism" in sub and sub["mechanism"].notna().any()  # the run's words: no modes needed
    m = mechanisms(sub, None if words else _modes_for(fpath, sub))
    fl["mechanism_text"] = m["text"].reindex(fl.index)
    fl["mechanism_what"] = m["what"].reindex(fl.index)
    hit = fl.set_index(["config_id", "case", "condition"])[["mechanism_text", "mechanism_what"]].reindex(crit)
    return fl, clear.assign(
        mechanism_text=hit["mechanism_text"].to_numpy(), mechanism_what=hit["mechanism_what"].to_numpy()
    )


def write_report(cfg, *, figures: str | Path | None = None) -> Path:
    """Write reports/NAME/report.html (atomic) for the finished run of ``cfg``;
    returns the page's path.  ``figures``: a folder to save the figures to as PNG
    files as well.  InputError (one line) when a table of the run is missing."""
    from sweep.report.explore import explorer
    from sweep.report.summary import summary_html

    t0 = time.perf_counter()
    out = cfg.out_dir
    run_json = _need(out / "run.json", cfg)
    fpath = _need(out / "frequencies.parquet", cfg)
    cpath = _need(out / "configurations.parquet", cfg)
    vpath = _need(out / "violations.parquet", cfg)
    info = _read_run(run_json, cfg)
    _verify_datasets(out, info)
    stations = station_columns(cpath)
    apath = out / "audit.parquet"
    audit = pd.read_parquet(apath) if apath.exists() else None
    cases = list(info.cases)
    dg = None
    if is_large(out):  # partitioned: every table streamed once (sweep.report.digest)
        from sweep.report.explore import MAX_LOADINGS

        dg = digest(out, info, stations, cases, shown_max=MAX_LOADINGS, top=TOP, worst=SHOWN)
        conf = dg.conf
    else:
        conf = pd.read_parquet(cpath).set_index("config_id")
    page = _Page(conf, stations, {})
    sec: dict[str, list[str]] = {k: [] for k in ("clean", "spread", "mass", "station")}
    audit_labels = []
    rigid: dict[str, int] = {}
    for case in cases:
        modes = info.clean(case)
        clean = pd.DataFrame(
            {
                "mode": [m.mode for m in modes],
                "label": [m.label for m in modes],
                "frequency_hz": [m.frequency_hz for m in modes],
                "rigid": [m.rigid for m in modes],
            }
        )
        rigid[case] = int(clean["rigid"].sum())
        if dg is None:
            long = _read_case(fpath, case)
            _case(page, cfg, case, clean, long, sec)
        else:
            long = dg.labelled[case]
            _case(page, cfg, case, clean, long, sec, dg.modes[case], dg.solved[case])
        if audit is not None:
            a = long[long["config_id"].isin(set(audit["config_id"]))]
            audit_labels.append(
                pd.DataFrame(
                    {
                        "config_id": a["config_id"].astype(str),
                        "case": case,
                        "mode": a["mode"],
                        "label": a["label"].astype(str),
                    }
                )
            )
        del long
    if dg is None:
        violations = pd.read_parquet(vpath)
        flutter_rows = violations["type"].astype(str) == "flutter"
        allv, nfv = violations[~flutter_rows], int(flutter_rows.sum())
        fl, clear = _flutter_tables(out)
    else:
        allv, nfv = dg.violations, _flutter_violations(vpath)
        fl, clear = dg.flutter, (dg.clear if dg.flutter is not None else None)
    if audit is not None:
        audit = (
            audit.merge(pd.concat(audit_labels), on=["config_id", "case", "mode"], how="left")
            if audit_labels
            else audit.assign(label=None)
        )
    explore_html, sampled_note, bnd = "", "", None
    if fl is not None and clear is not None:
        from sweep.report.explore import with_boundary

        fl, clear = _with_mechanisms(fpath, fl, clear)
        vgp, bp = out / "vg.parquet", out / "boundary.parquet"
        if dg is None:
            bnd = pd.read_parquet(bp) if bp.exists() else None
        else:
            bnd = dg.boundary
        fl = with_boundary(fl, bnd)
        ex = explorer(
            fl,
            clear,
            conf,
            stations,
            info,
            pd.read_parquet(vgp) if vgp.exists() else None,
            bnd,
            page.loading,
            total=None if dg is None else dg.loadings,
        )
        explore_html = ex.html
        if ex.sampled:
            sampled_note = f"The interactive views hold {ex.loadings_shown:,} of the {ex.loadings_total:,} loadings."
    warn = info.database_warnings
    tm, thr = info.timings_s, info.throughput_configurations_per_s
    rigid_txt = ", ".join(f"{r} in {c}" for c, r in rigid.items())
    run_rows = [
        ("config", f"{cfg.path} (sha256 {info.config_sha256[:12]})"),
        ("database", f"{info.database} (sha256 {info.database_sha256[:12]})"),
        ("cases", ", ".join(cases)),
        (
            "configurations",
            f"{info.configurations} (of {info.raw_combinations} raw combinations admitted by the rules)",
        ),
        (
            "modes per case",
            f"{info.modes_per_case}, rigid-body modes among them ({rigid_txt})"
            if any(rigid.values())
            else f"{info.modes_per_case}, no rigid-body mode (the model is constrained)",
        ),
        ("failed configurations", info.failed_configurations),
        (
            "run time",
            f"{_f(tm.get('total_s'), '.1f')} s (solve {_f(tm.get('solve_s'), '.1f')} s, audit "
            f"{_f(tm.get('audit_s'), '.1f')} s) on {_plural(info.jobs, 'worker')}",
        ),
        ("throughput", f"{_f(thr, '.3g')} configuration-cases/s (solve phase)"),
        ("tool", f"sweep {info.tool_version}"),
    ]
    stale = (
        ""
        if info.config_sha256 == cfg.sha256
        else (
            f'<p class="note">The config has changed since this run (sha256 {cfg.sha256[:12]} now, '
            f"{_E(info.config_sha256[:12])} in run.json): "
            "the checks were judged by the run, on the run's config. Run <code>sweep run "
            f"{_E(str(cfg.path))}</code> again to judge the current config's.</p>"
        )
    )
    top = summary_html(cfg, info, run_json, fl, clear, page.loading, info.checks, _criterion(bnd), dg)
    links = " ".join(f'<a href="{_E(p.name)}">{_E(p.name)}</a>' for p in sorted(out.glob("*.parquet")))

    def fold(body: str, what: str) -> str:
        return f"<details><summary>{_E(what)}</summary>{body}</details>"

    parts = [
        ("clearance", "Flutter clearance", _clearance_html(page, info, fl, clear, nfv, dg)),
        ("flutter", "Flutter", _flutter_html(page, out, info, fl, min(rigid.values(), default=0), dg is not None)),
        ("checks", "Frequency-placement checks", _checks_html(page, cfg, allv, info.checks, vpath, dg is not None)),
        ("audit", "Audit against the direct solution", _audit_html(page, audit, info)),
        ("run", "What was run", stale + _table(["item", "value"], run_rows)),
        ("clean", "Clean aircraft modes", '<div class="side">' + "".join(sec["clean"]) + "</div>"),
        (
            "spread",
            "Mode frequencies across the loadings",
            "<p>Every elastic mode of the clean aircraft that the tracking found in at least one loading: "
            "its frequency over those loadings, the median MAC of the label (low: the tracking is unsure), and "
            "the loadings at the two extremes.</p>" + "".join(sec["spread"]),
        ),
        ("mass", "Frequency against total store mass", "".join(sec["mass"])),
        (
            "station",
            "Store effects per station",
            "<p>Median frequency of the key modes over the loadings that carry the store on that station "
            "(every other station as enumerated), and its change from the median with that station empty.</p>"
            + "".join(sec["station"]),
        ),
        (
            "warnings",
            "Database guideline warnings",
            "<ul>" + "".join(f"<li>{_E(w)}</li>" for w in warn) + "</ul>"
            if warn
            else "<p>None: the database met the guidelines its build checks.</p>",
        ),
    ]
    # every section below the interactive views is folded (one click opens it), so that the
    # page stays bounded in height; its heading stays visible
    body = "".join(
        f'<section id="{k}"><h2>{_E(t)}</h2>' + (fold(h, "show") if k != "warnings" else h) + "</section>"
        for k, t, h in parts
    )
    heads = ([("explore", "Explore the loadings")] if explore_html else []) + [(k, t) for k, t, _ in parts]
    nav = "".join(f'<a href="#{k}">{_E(t)}</a>' for k, t in heads)
    explore = f'<section id="explore"><h2>Explore the loadings</h2>{explore_html}</section>' if explore_html else ""
    sub = f"{_plural(info.configurations, 'loading')}, {_plural(len(cases), 'case')}"
    if info.flutter is not None:
        sub += f", {_plural(len(info.flutter.conditions), 'flight condition')}"
    page_html = (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" '
        'content="width=device-width, initial-scale=1">'
        f"<title>Flutter clearance: {_E(cfg.name)}</title><style>{CSS}</style></head><body>"
        f"<header><h1>Flutter clearance and store-loading modes: {_E(cfg.name)}</h1>"
        f'<p class="sub">{sub}; Karpel\'s fictitious-mass coupling. Written by sweep {__version__} on '
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} in {time.perf_counter() - t0:.1f} s. "
        f"{_E(sampled_note)} Tables: {links}.</p></header>{top}<nav>{nav}</nav>{explore}{body}</body></html>"
    )
    path = out / "report.html"
    _atomic_write(path, page_html)
    if figures is not None:
        Path(figures).mkdir(parents=True, exist_ok=True)
        for name, png in page.saved.items():
            (Path(figures) / f"{name}.png").write_bytes(png)
    return path
