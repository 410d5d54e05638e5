"""``sweep report`` of a partitioned run (issue 27): every table streamed, the page bounded.

The run is test_report's small config with ``[run] partition_above = 0`` (so frequencies
and flutter are folders, and clearance, boundary and violations are written batch by batch).
The streamed aggregates (:mod:`sweep.report.digest`) are checked against plain pandas on the
whole tables, read here in one piece: the verdicts per (case, condition), per station store
(the median margin within the histogram's bin), per mode label, the least-cleared loadings
and the checks' worst violations.  With the embedded loadings capped below the run's, the
page holds the least cleared and a sample, and says so."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from sweep.inputs.config import load_config
from sweep.report import write_report
from sweep.report.digest import MARGIN_BIN, digest, is_large
from sweep.runner.pipeline import run

from .test_report import write_config

SHOWN = 16  # loadings embedded in the capped page (8 least cleared, 8 drawn)


@pytest.fixture(scope="module")
def large(tmp_path_factory):
    d = tmp_path_factory.mktemp("large")
    p = write_config(d, "large")
    text = p.read_text().replace("batch_size = 32\n", "batch_size = 32\npartition_above = 0\n")
    text = text.replace("fraction = 0.2\n", "fraction = 0.5\n")
    p.write_text(text)
    cfg = load_config(p)
    run(cfg, progress=False, announce=lambda *_: None)
    return cfg


def tables(cfg):
    out = cfg.out_dir
    f = pd.read_parquet(out / "flutter.parquet").astype({"config_id": str, "case": str, "condition": str})
    c = pd.read_parquet(out / "clearance.parquet").astype({"config_id": str})
    conf = pd.read_parquet(out / "configurations.parquet").astype({"config_id": str}).set_index("config_id")
    return f, c, conf


def the_digest(cfg, shown=4000):
    from sweep.records import RunRecord
    from sweep.report.page import station_columns

    out = cfg.out_dir
    info = RunRecord.from_json((out / "run.json").read_text())
    stations = station_columns(out / "configurations.parquet")
    return digest(out, info, stations, list(info.cases), shown_max=shown, top=10, worst=40), stations


def test_the_streamed_aggregates_are_those_of_the_whole_tables(large):
    cfg = large
    assert is_large(cfg.out_dir)
    f, c, conf = tables(cfg)
    dg, stations = the_digest(cfg)
    assert dg.loadings == len(c) and set(c["config_id"]) <= set(conf.index)
    # per flight condition: rows, crossings, not cleared, the lowest flutter speed
    agg = dg.conditions.set_index("condition")
    for cond, g in f.groupby("condition"):
        a = agg.loc[cond]
        assert (a["rows"], a["hit"], a["not_cleared"]) == (
            len(g),
            g["flutter_speed_m_s"].notna().sum(),
            g["cleared"].eq(False).sum(),
        )
        assert a["v_min"] == g["flutter_speed_m_s"].min()
    # per (case, condition): the summary's verdict counts
    v = dg.verdicts.set_index(["case", "condition"])
    for (case, cond), g in f.groupby(["case", "condition"]):
        r = v.loc[(case, cond)]
        assert (r["rows"], r["not_cleared"], r["cleared"], r["no_verdict"]) == (
            len(g),
            g["cleared"].eq(False).sum(),
            g["cleared"].eq(True).sum(),
            g["cleared"].isna().sum(),
        )
    # per station store: clearance.parquet joined with configurations.parquet
    j = c.set_index("config_id").join(conf[stations])
    st = dg.stations.set_index(["station", "store"])
    assert len(st) == sum(j[s].nunique() for s in stations)
    for s in stations:
        for store, g in j.groupby(s, observed=True):
            r = st.loc[(s, str(store))]
            assert (r["loadings"], r["not_cleared"]) == (len(g), g["cleared"].eq(False).sum())
            speeds = g["flutter_speed_m_s"]
            assert r["v_min"] == speeds.min() or (np.isinf(r["v_min"]) and speeds.isna().all())
            m = g["margin_percent"].dropna()
            if len(m):
                assert r["margin_min"] == m.min()
                # the histogram median: within a bin of the exact one (between the two middle values)
                lo, hi = np.sort(m)[(len(m) - 1) // 2], np.sort(m)[len(m) // 2]
                assert lo - MARGIN_BIN <= r["margin_median"] <= hi + MARGIN_BIN
    # per mode label: count, extremes and where they are
    fr = pd.read_parquet(cfg.out_dir / "frequencies.parquet").astype({"config_id": str, "case": str})
    fr = fr[fr["label"].notna()].astype({"label": str})
    for case, g in fr.groupby("case"):
        m = dg.modes[case]
        assert dg.solved[case] == g["config_id"].nunique()
        for lab, h in g.groupby("label"):
            assert (m.at[lab, "count"], m.at[lab, "min"], m.at[lab, "max"]) == (
                len(h),
                h["frequency_hz"].min(),
                h["frequency_hz"].max(),
            )
            assert h.loc[h["frequency_hz"] == m.at[lab, "min"], "config_id"].eq(m.at[lab, "argmin"]).any()
    # each check's worst violations
    viol = pd.read_parquet(cfg.out_dir / "violations.parquet").astype({"check": str, "config_id": str})
    checks = viol[~viol["type"].astype(str).isin(["flutter", "damping"])]
    for name, g in checks.groupby("check"):
        want = g.sort_values("margin").head(40)["margin"].to_numpy()
        got = dg.violations[dg.violations["check"] == name].sort_values("margin")["margin"].to_numpy()
        assert np.array_equal(got, want)


def test_a_capped_page_embeds_the_least_cleared_and_a_sample(large):
    cfg = large
    f, c, conf = tables(cfg)
    dg, _ = the_digest(cfg, shown=SHOWN)
    order = c.assign(m=c["margin_percent"].fillna(np.inf), v=c["flutter_speed_m_s"].fillna(np.inf))
    least = list(order.sort_values(["m", "v", "config_id"])["config_id"].head(SHOWN // 2))
    assert list(dg.shown[: SHOWN // 2]) == least and dg.least == SHOWN // 2
    assert len(dg.shown) == SHOWN == len(set(dg.shown)) and set(dg.shown) <= set(c["config_id"])
    # the rows the page embeds are those loadings' rows of flutter.parquet (and the lowest ones)
    assert set(dg.shown) <= set(dg.flutter["config_id"])
    lowest = f.dropna(subset=["flutter_speed_m_s"]).sort_values("flutter_speed_m_s")["flutter_speed_m_s"].head(10)
    assert np.array_equal(np.sort(dg.lowest["flutter_speed_m_s"].to_numpy()), lowest.to_numpy())


def test_the_page_of_a_partitioned_run(large, monkeypatch):
    import sweep.report.explore as explore

    cfg = large
    f, c, conf = tables(cfg)
    monkeypatch.setattr(explore, "MAX_LOADINGS", SHOWN)
    page = write_report(cfg).read_text()
    n = len(c)
    assert f"{SHOWN:,} of the {n:,} loadings are here" in page
    no = int(c["cleared"].eq(False).sum())
    assert re.search(rf"{no:,} of {n:,} loadings NOT cleared", page)
    assert f"{len(f):,} loading-case-conditions solved" in page
    assert "loadings shown on this page" in page


def test_the_page_of_a_partitioned_run_in_headless_chromium(large, monkeypatch, tmp_path):
    """The capped page of a partitioned run loads in a real browser without console errors,
    its verdict on the first screen and the loadings' table filled."""
    import shutil

    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    import sweep.report.explore as explore

    from .test_report import CHROMEDRIVER, CHROMIUM, _chromium_or_skip

    webdriver = _chromium_or_skip()
    monkeypatch.setattr(explore, "MAX_LOADINGS", SHOWN)
    path = write_report(large)
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    profile = tmp_path / "profile"
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-dev-shm-usage",
        "--disable-background-networking",
        "--window-size=1400,900",
        f"--user-data-dir={profile}",
    ):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=opts)
    try:
        driver.get(path.resolve().as_uri())
        assert driver.execute_script("return document.readyState") == "complete"
        verdict = driver.find_element(By.CSS_SELECTOR, ".verdict")
        assert verdict.is_displayed() and "NOT cleared" in verdict.text
        rows = driver.find_elements(By.CSS_SELECTOR, "#loadings tbody tr")
        assert len(rows) == SHOWN
        severe = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert not severe, severe
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
