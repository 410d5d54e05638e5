"""The summary at the top of the report: what a flutter engineer needs on one screen
(1400 x 900 px): the verdict counts per case, flight condition and criterion, the
least-cleared loadings with their stores, what flutters in words, both audits'
verdicts beside their tolerances, the placement checks, and the run's provenance.

Everything here is read from the run's tables and run.json; nothing is recomputed
but counts.
"""

from __future__ import annotations

import html
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sweep.records import CheckVerdict, RunRecord

__all__ = ["summary_html", "flutter_groups", "provenance"]

_E = html.escape
WORST = 5  # least-cleared loadings listed
GROUPS = 4  # mechanisms listed


def _n(x) -> str:
    return f"{int(x):,}"


def _pct(x, fmt="+.1f") -> str:
    return "-" if x is None or not np.isfinite(x) else format(x, fmt)


def flutter_groups(crit: pd.DataFrame) -> pd.DataFrame:
    """The loadings not cleared grouped by what flutters at their critical row (its words
    without the row's numbers, ``mechanism_what``): how many loadings, the frequency range
    and the lowest flutter speed; most loadings first.  ``crit``: one row per loading not
    cleared with columns mechanism_what, flutter_frequency_hz, flutter_speed_m_s."""
    m = crit.dropna(subset=["mechanism_what"])
    if m.empty:
        return pd.DataFrame(columns=["what", "loadings", "f_min", "f_max", "v_min"])
    g = m.groupby("mechanism_what")
    out = pd.DataFrame(
        {
            "loadings": g.size(),
            "f_min": g["flutter_frequency_hz"].min(),
            "f_max": g["flutter_frequency_hz"].max(),
            "v_min": g["flutter_speed_m_s"].min(),
        }
    )
    out = out.rename_axis("what").reset_index()
    return out.sort_values(["loadings", "v_min"], ascending=[False, True], kind="stable").reset_index(drop=True)


def _git_commit() -> str | None:
    """The commit of the code writing the report, when it runs from a git checkout."""
    try:
        r = subprocess.run(
            ["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() or None if r.returncode == 0 else None


def provenance(cfg, info: RunRecord, run_json: Path) -> list[tuple[str, str]]:
    """(item, text) rows: config and database with their SHA-256, sweep version, commit, date."""
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(run_json.stat().st_mtime)) + " (run.json written)"
    rows = [
        ("config", f"{cfg.path} (sha256 {info.config_sha256[:12]})"),
        ("database", f"{Path(info.database).name} (sha256 {info.database_sha256[:12]})"),
        ("sweep", info.tool_version),
        ("commit", f"{_git_commit() or '?'} (of the report's code; run.json records none)"),
        ("run", str(when)),
    ]
    return rows


def _audit_lines(info: RunRecord) -> list[tuple[str, str, bool | None]]:
    """(what, text, passed) for the frequency audit and the flutter audit."""
    out: list[tuple[str, str, bool | None]] = []
    a = info.audit
    if a.configurations or a.notes:
        mt = a.mass_tolerance_percent
        wm = a.worst_generalized_mass_error_percent
        mass = (
            f"; generalized mass {_pct(wm, '.3f')} % (tolerance {mt} %)"
            if mt is not None
            else f"; generalized mass {_pct(wm, '.3f')} % (no tolerance: [audit] mass_tolerance_percent unset)"
        )
        out.append(
            (
                "modes audit",
                f"{a.configurations} loading-cases against the direct solution: largest |frequency error| "
                f"{_pct(a.worst_frequency_error_percent, '.4f')} % (tolerance {a.tolerance_percent} %)" + mass,
                a.passed,
            )
        )
    fa = info.flutter_audit
    if fa is not None:
        out.append(
            (
                "flutter audit",
                f"{fa.rows} loading-case-conditions against direct flutter: largest |flutter-speed error| "
                f"{_pct(fa.worst_error_percent, '.4f')} % (tolerance {fa.tolerance_percent} %)"
                + (f"; {fa.failure}" if fa.failure else ""),
                fa.passed,
            )
        )
    return out


def _failed_by(g: pd.DataFrame) -> str:
    """The rows not cleared counted by the criterion they fail (``failed``: bits of
    sweep.report.explore.CRITERIA)."""
    from sweep.report.explore import CRITERIA

    if "failed" not in g:
        return "-"
    bits = g["failed"].to_numpy(dtype=int)
    text = [f"{name} {_n((bits & b).astype(bool).sum())}" for name, b in CRITERIA.items() if (bits & b).any()]
    return ", ".join(text) or "-"


def _verdict_table(f: pd.DataFrame, limits: dict) -> str:
    rows = []
    for (case, cond), g in f.groupby(["case", "condition"], sort=False):
        hit = g["flutter_speed_m_s"].dropna()
        lim = limits.get(cond)
        rho = float(g["density_kg_m3"].iloc[0])
        rows.append(
            "<tr>"
            f"<td>{_E(case)}</td><td>{_E(cond)}</td>"
            + (
                f'<td class="num">{lim:.1f} TAS ({lim * np.sqrt(rho / 1.225):.1f} EAS)</td>'
                if lim is not None
                else "<td>-</td>"
            )
            + f'<td class="num">{_n(len(g))}</td>'
            f'<td class="num bad">{_n(g["cleared"].eq(False).sum())}</td>'
            f'<td class="num good">{_n(g["cleared"].eq(True).sum())}</td>'
            f'<td class="num">{_n(g["cleared"].isna().sum())}</td>'
            f"<td>{_E(_failed_by(g))}</td>"
            f'<td class="num">{"-" if hit.empty else f"{hit.min():.1f}"}</td></tr>'
        )
    head = (
        "<tr><th>case</th><th>condition</th><th>clearance speed [m/s]</th><th>loadings</th><th>not cleared</th>"
        "<th>cleared</th><th>no verdict</th><th>failed by</th><th>lowest V<sub>f</sub> [m/s TAS]</th></tr>"
    )
    return f'<table class="tight"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'


def _verdict_rows(v: pd.DataFrame, limits: dict) -> str:
    """:func:`_verdict_table` from a large run's aggregates (:class:`sweep.report.digest.Digest`
    ``verdicts``: per (case, condition) rows, not cleared, cleared, no verdict, the rows
    failing each criterion, the lowest flutter speed and the density)."""
    from sweep.report.explore import CRITERIA

    rows = []
    for r in v.itertuples():
        lim = limits.get(r.condition)
        bits = r.bits if isinstance(r.bits, dict) else {}
        failed = ", ".join(f"{name} {_n(bits[b])}" for name, b in CRITERIA.items() if bits.get(b)) or "-"
        rows.append(
            "<tr>"
            f"<td>{_E(r.case)}</td><td>{_E(r.condition)}</td>"
            + (
                f'<td class="num">{lim:.1f} TAS ({lim * np.sqrt(r.rho / 1.225):.1f} EAS)</td>'
                if lim is not None
                else "<td>-</td>"
            )
            + f'<td class="num">{_n(r.rows)}</td>'
            f'<td class="num bad">{_n(r.not_cleared)}</td>'
            f'<td class="num good">{_n(r.cleared)}</td>'
            f'<td class="num">{_n(r.no_verdict)}</td>'
            f"<td>{_E(failed)}</td>"
            f'<td class="num">{"-" if not np.isfinite(r.v_min) else f"{r.v_min:.1f}"}</td></tr>'
        )
    head = (
        "<tr><th>case</th><th>condition</th><th>clearance speed [m/s]</th><th>loadings</th><th>not cleared</th>"
        "<th>cleared</th><th>no verdict</th><th>failed by</th><th>lowest V<sub>f</sub> [m/s TAS]</th></tr>"
    )
    return f'<table class="tight"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'


def summary_html(
    cfg,
    info: RunRecord,
    run_json: Path,
    f: pd.DataFrame | None,
    clear: pd.DataFrame | None,
    describe,
    checks: tuple[CheckVerdict, ...],
    criterion: str | None = None,
    dg=None,
) -> str:
    """The summary block.  ``f``: flutter.parquet with a ``mechanism_text`` column (None
    without flutter); ``clear``: clearance per loading; ``describe(config_id)``: the
    loading in words; ``checks``: per placement check and case its counts; ``criterion``:
    the clearance criterion in words (default: the fixed conditions' clearance speed).
    ``dg``: a large run's :class:`~sweep.report.digest.Digest` (``f`` and ``clear`` then hold
    the shown loadings, least cleared first; the counts and groups are the digest's)."""
    parts = []
    if f is not None and clear is not None and len(clear):
        n = len(clear)
        no, yes = int(clear["cleared"].eq(False).sum()), int(clear["cleared"].eq(True).sum())
        if dg is not None and info.flutter is not None:
            n, no, yes = dg.loadings, info.flutter.loadings_not_cleared, info.flutter.loadings_cleared
        unk = n - no - yes
        crit = criterion or (
            "flutter speed at least the condition's clearance speed (true airspeed) in every case and condition"
        )
        big = (
            f'<p class="verdict"><span class="{"bad" if no else "good"}">{_n(no)} of {_n(n)} loadings NOT cleared'
            f'</span> &middot; <span class="good">{_n(yes)} cleared</span>'
            + (f" &middot; {_n(unk)} without a verdict" if unk else "")
            + f'</p><p class="crit">Criterion: {_E(str(crit))}.</p>'
        )
        limits = {c.name: c.clearance_speed_m_s for c in (info.flutter.conditions if info.flutter else ())}
        parts.append(big + (_verdict_table(f, limits) if dg is None else _verdict_rows(dg.verdicts, limits)))
        # what flutters: the critical rows of the loadings not cleared
        if dg is None:
            keyed = f.assign(config_id=f["config_id"].astype(str), case=f["case"].astype(str))
            cr = clear[clear["cleared"].eq(False)][["config_id", "critical_case", "critical_condition"]].astype(str)
            rows = keyed.merge(
                cr,
                left_on=["config_id", "case", "condition"],
                right_on=["config_id", "critical_case", "critical_condition"],
            )
            grp = flutter_groups(rows)
        else:
            grp = dg.groups
        if len(grp):
            items = "".join(
                f"<li><b>{_n(r.loadings)}</b> loadings: {_E(r.what)}, {r.f_min:.2f}"
                + (f"-{r.f_max:.2f}" if r.f_max - r.f_min >= 0.005 else "")
                + f" Hz, from {r.v_min:.1f} m/s TAS</li>"
                for r in grp.head(GROUPS).itertuples()
            )
            more = len(grp) - GROUPS
            parts.append(
                f"<h3>What flutters (not cleared, at the critical condition)</h3><ul class='what'>{items}</ul>"
                + (f'<p class="load">and {more} other mechanism(s): see the table below.</p>' if more > 0 else "")
            )
    elif f is None:
        parts.append('<p class="verdict">No flutter in this run: add a <code>[flutter]</code> table.</p>')
    left = "".join(parts)

    right = []
    if clear is not None and len(clear):
        w = clear[clear["cleared"].eq(False)].head(WORST)
        if len(w):
            li = "".join(
                f"<tr><td><code>{_E(str(r.config_id))}</code><br><span class='load'>{_E(describe(r.config_id))}</span>"
                f'</td><td class="num">{_pct(r.margin_percent)} %</td><td class="num">{r.flutter_speed_m_s:.1f}</td>'
                f"<td>{_E(str(r.critical_case))}, {_E(str(r.critical_condition))}</td></tr>"
                for r in w.itertuples()
            )
            right.append(
                f"<h3>The {len(w)} least cleared</h3><table class='tight'><thead><tr><th>loading</th><th>margin</th>"
                f"<th>V<sub>f</sub> [m/s]</th><th>where</th></tr></thead><tbody>{li}</tbody></table>"
            )
    audits = _audit_lines(info)
    judged = [c for c in checks if c.judged]
    if judged:
        bad = [c for c in judged if c.violations]
        audits.append(
            (
                "placement checks",
                f"{len(bad)} of {len(judged)} (check, case) violated"
                + (": " + "; ".join(f"{c.check} ({c.case}): {c.loadings} loadings" for c in bad[:3]) if bad else ""),
                not bad,
            )
        )
    if audits:
        li = "".join(
            f"<li><b>{_E(w)}</b> "
            + (
                f'<span class="good">{"met" if w == "placement checks" else "passed"}</span>'
                if ok
                else f'<span class="bad">{"VIOLATED" if w == "placement checks" else "FAILED"}</span>'
                if ok is False
                else ""
            )
            + f": {_E(t)}</li>"
            for w, t, ok in audits
        )
        right.append(f"<h3>Audits and checks</h3><ul class='what'>{li}</ul>")
    prov = provenance(cfg, info, run_json)
    right.append(
        "<h3>Provenance</h3><table class='tight prov'><tbody>"
        + "".join(f"<tr><th>{_E(k)}</th><td>{_E(v)}</td></tr>" for k, v in prov)
        + "</tbody></table>"
    )
    return f'<div class="summary"><div>{left}</div><div>{"".join(right)}</div></div>'
