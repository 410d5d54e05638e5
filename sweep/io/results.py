"""Parquet tables of a sweep: schemas, units and atomic writers.

This is the only module that touches pyarrow.  Every file is written under a
temporary name in its folder and renamed into place when complete, so a
reader (pandas.read_parquet) never sees a half-written table.  Units are in
each field's metadata (``units``) and, for every column, in the schema
metadata key ``sweep.units`` (JSON).  docs/results.md documents the tables.

Every file carries Parquet page checksums (a CRC-32 of each data and dictionary
page, ``write_page_checksum``) and sweep's readers verify them
(``page_checksum_verification``).  They do not cover the page headers or the
footer (schema, key-value metadata, offsets), so the runner also records a
whole-file SHA-256 of every part (:mod:`sweep.runner.integrity`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from sweep import __version__
from sweep.io.atomic import atomic_path, temporary_name

__all__ = [
    "FREQUENCY_UNITS",
    "frequency_schema",
    "frequency_table",
    "configurations_schema",
    "configurations_table",
    "audit_table",
    "write_table",
    "StreamWriter",
    "read_table",
    "read_part",
    "conform",
    "metadata_of",
    "with_metadata",
    "distinct_config_ids",
    "KeySummary",
    "key_summary",
    "FLUTTER_UNITS",
    "flutter_schema",
    "flutter_table",
    "VG_UNITS",
    "vg_table",
    "CLEARANCE_UNITS",
    "clearance_table",
    "boundary_table",
    "BOUNDARY",
    "FLUTTER_AUDIT_UNITS",
    "flutter_audit_table",
    "read_labelled",
    "violations_table",
]


@dataclass(frozen=True)
class Column:
    """One column of a result table, stated once: its name, Arrow type, nullability, unit
    (as docs/results.md's tables give it: Hz, kg, m/s, kg/m^3, %, 1, or - for none), the
    units text of the field's metadata, and its meaning (docs/results.md's tables)."""

    name: str
    type: pa.DataType
    nullable: bool
    unit: str
    units: str
    doc: str


@dataclass(frozen=True)
class Table:
    """A result table: its name (the file is NAME.parquet), its columns in order, and
    whether a run writes it only with ``[flutter]``.  The Parquet schema, the units
    metadata and docs/results.md's column tables all come from here."""

    name: str
    columns: tuple[Column, ...]
    flutter: bool = False
    envelope: bool = False  # written only with an [envelope] too

    @property
    def file(self) -> str:
        return f"{self.name}.parquet"

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.columns]

    def column(self, name: str) -> Column:
        return next(c for c in self.columns if c.name == name)

    def units(self) -> dict[str, str]:
        """Column -> units text (the schema metadata key ``sweep.units``)."""
        return {c.name: c.units for c in self.columns}

    def schema(self, meta: dict[str, str] | None = None) -> pa.Schema:
        """The Parquet schema: each field with its ``units`` metadata, the schema with
        ``sweep.units`` (JSON), ``sweep.table`` and ``sweep.version``, and ``meta``."""
        return _schema(self.columns, self.units(), self.name, meta)

    def doc_table(self) -> str:
        """docs/results.md's table of the columns: column, type, units, meaning."""
        rows = ["| column | type | units | meaning |", "|---|---|---|---|"]
        rows += [f"| `{c.name}` | {_type_name(c.type)} | {c.unit} | {c.doc} |" for c in self.columns]
        return "\n".join(rows)


def _type_name(t: pa.DataType) -> str:
    """A column type as docs/results.md names it: string, category, float64, int16, ..."""
    if pa.types.is_dictionary(t):
        return "category"
    if pa.types.is_list(t):
        return f"list<{_type_name(t.value_type)}>"
    return {"double": "float64"}.get(str(t), str(t))


def _schema(
    columns: tuple[Column, ...], units: dict[str, str], kind: str, meta: dict[str, str] | None = None
) -> pa.Schema:
    fs = [pa.field(c.name, c.type, nullable=c.nullable, metadata={"units": c.units}) for c in columns]
    md = {"sweep.units": json.dumps(units), "sweep.table": kind, "sweep.version": __version__}
    return pa.schema(fs, metadata={**md, **(meta or {})})


def _dictionary(index_type=pa.int32()) -> pa.DataType:
    return pa.dictionary(index_type, pa.string())


#: the station columns of configurations.parquet (one per station, in the config's order)
STATION_COLUMN = Column(
    "station",
    _dictionary(pa.int16()),
    False,
    "-",
    "catalogue store or 'empty'",
    "the store on that station, or `empty`",
)

FREQUENCIES = Table(
    "frequencies",
    (
        Column(
            "config_id",
            pa.string(),
            False,
            "-",
            "-",
            "stable ID of the loading (docs/enumeration.md): the same loading has the same ID in every run and config",
        ),
        Column(
            "case",
            _dictionary(pa.int8()),
            False,
            "-",
            "- (boundary-condition case: symmetric, antisymmetric, full, clamped, ...)",
            "boundary-condition case of the database: `symmetric` or `antisymmetric` for a half model, the recipe's "
            "case names otherwise",
        ),
        Column(
            "mode",
            pa.int16(),
            False,
            "-",
            "1-based mode number, rigid-body modes first",
            "1-based, ascending frequency; the rigid-body modes come first (3 in a half model)",
        ),
        Column(
            "frequency_hz",
            pa.float64(),
            False,
            "Hz",
            "Hz",
            "coupled natural frequency (Karpel Eq. 18); exactly 0 for rigid-body modes",
        ),
        Column(
            "generalized_mass",
            pa.float64(),
            True,
            "kg",
            "kg (mode scaled to unit maximum displacement, Karpel Eq. 25)",
            "generalized mass with the mode scaled to unit maximum displacement over the output translations "
            "(aircraft output grids and store output points), the normalisation of the paper's Eq. 25; a mode whose "
            "output translations all vanish (a torsion mode of a beam whose grids lie on its axis) is scaled "
            "instead to unit displacement at `[aircraft] reference_length_m` from its axis, max(L_ref x output "
            "rotation) = 1; null only for a mode that moves no output row at all",
        ),
        Column(
            "label",
            _dictionary(),
            True,
            "-",
            "- (the reference mode it is identified with; null: none)",
            "the reference mode this mode is **identified** with (below); null when no reference matches well enough",
        ),
        Column(
            "label_kind",
            _dictionary(pa.int8()),
            True,
            "-",
            "- (rigid, clean or store)",
            "what the label names: `rigid` (an aircraft rigid-body mode), `clean` (an elastic clean-aircraft mode) "
            "or `store` (a store's clamped mode)",
        ),
        Column(
            "label_station",
            _dictionary(pa.int16()),
            True,
            "-",
            "- (station of a store-mode label; null for aircraft modes)",
            "for a store-mode label, the station it is on; null for aircraft modes",
        ),
        Column(
            "label_store",
            _dictionary(),
            True,
            "-",
            "- (store of a store-mode label; null for aircraft modes)",
            "for a store-mode label, the store; null for aircraft modes",
        ),
        Column(
            "label_mac",
            pa.float64(),
            True,
            "1",
            "1 (mass-weighted MAC with the label's reference mode; null: not identified)",
            "mass-weighted MAC with the label's reference mode, at least `[labels] min_mac` (0.5); null when not "
            "identified",
        ),
        Column(
            "candidate",
            _dictionary(),
            True,
            "-",
            "- (the reference mode it resembles most, identified or not)",
            "the reference this mode resembles most, identified or not: for looking into mixed modes",
        ),
        Column(
            "candidate_mac",
            pa.float64(),
            True,
            "1",
            "1 (mass-weighted MAC with the candidate)",
            "the mass-weighted MAC with the candidate",
        ),
        Column(
            "store_energy_fraction",
            pa.float64(),
            False,
            "1",
            "1 (share of the mode's kinetic energy in the stores)",
            "share of the mode's kinetic energy in the stores (rigid and elastic store motion)",
        ),
        Column(
            "station_max",
            _dictionary(pa.int16()),
            True,
            "-",
            "- (station whose store holds most of the mode's kinetic energy)",
            "station whose store holds most of that energy; null when no store is loaded",
        ),
    ),
)

#: configurations.parquet without its station columns (they follow config_id); status and
#: mirror_of only after a run (mirror_of with mirror-image copying)
CONFIGURATIONS = Table(
    "configurations",
    (
        Column("config_id", pa.string(), False, "-", "-", "the loading"),
        Column("total_store_mass_kg", pa.float64(), False, "kg", "kg", "sum of the catalogue masses (pylons included)"),
        Column("store_count", pa.int16(), False, "-", "-", "stations loaded"),
        Column(
            "status",
            pa.string(),
            False,
            "-",
            "'ok' or the failure, per case",
            "`ok`, or `failed (case: message; ...)` for a configuration whose coupled eigenproblem could not be solved",
        ),
        Column(
            "mirror_of",
            pa.string(),
            True,
            "-",
            "- (the config_id of the mirror image whose rows, mirrored, this loading has; null: solved itself)",
            "the config_id of the mirror image whose rows, mirrored, this loading has; null: solved itself",
        ),
    ),
)

AUDIT = Table(
    "audit",
    (
        Column("config_id", pa.string(), False, "-", "-", "the audited loading"),
        Column("case", pa.string(), False, "-", "-", "the boundary-condition case"),
        Column(
            "mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode (null: a direct mode the coupling missed)",
            "1-based coupled mode; null for a direct mode the coupling missed",
        ),
        Column(
            "direct_mode",
            pa.int16(),
            True,
            "-",
            "1-based direct mode it paired with (null: none)",
            "the direct mode it paired with; null: none",
        ),
        Column("frequency_hz", pa.float64(), True, "Hz", "Hz (coupled)", "the coupled frequency"),
        Column(
            "direct_frequency_hz",
            pa.float64(),
            True,
            "Hz",
            "Hz (direct full-size solution)",
            "the direct full-size solution's",
        ),
        Column("frequency_error_percent", pa.float64(), True, "%", "% (Karpel Eq. 24)", "Eq. 24"),
        Column(
            "generalized_mass",
            pa.float64(),
            True,
            "kg",
            "kg, unit maximum displacement (coupled)",
            "unit maximum displacement (Eq. 25, the same fallback as frequencies.parquet), coupled",
        ),
        Column(
            "direct_generalized_mass",
            pa.float64(),
            True,
            "kg",
            "kg, unit maximum displacement (direct)",
            "the same, direct",
        ),
        Column(
            "generalized_mass_error_percent",
            pa.float64(),
            True,
            "%",
            "% (Karpel Eq. 25; null for rigid-body modes)",
            "Eq. 25; null for rigid-body modes (any basis of their subspace)",
        ),
        Column(
            "mac",
            pa.float64(),
            False,
            "1",
            "1 (coupled vs direct shape on every output row both have)",
            "MAC of the pair (for a rigid-body mode: the share of it in the direct rigid-body subspace)",
        ),
        Column(
            "status",
            pa.string(),
            False,
            "-",
            "ok, weak pair (MAC below 0.9), unpaired (no direct mode within the frequency window) or missed direct "
            "mode",
            "`ok`; `weak pair` (MAC below 0.9); `unpaired` (no direct mode within 10 %); `missed direct mode` (a "
            "direct mode within the compared range that no coupled mode paired with: a row with the coupled columns "
            "null)",
        ),
        Column(
            "reason", pa.string(), False, "-", "why the configuration is in the sample", "`clean`, `heaviest`, `sample`"
        ),
    ),
)

FLUTTER = Table(
    "flutter",
    (
        Column(
            "config_id",
            pa.string(),
            False,
            "-",
            "-",
            "the loading, as in the other tables",
        ),
        Column(
            "case",
            _dictionary(pa.int8()),
            False,
            "-",
            "- (boundary-condition case)",
            "the boundary-condition case",
        ),
        Column(
            "condition",
            _dictionary(pa.int16()),
            False,
            "-",
            "- (the flight condition's name, [flutter] conditions)",
            "the flight condition's `name` (`[flutter] conditions`; e.g. `M0.8 sea level`, or `M0.8 ISA 3000 m` "
            "when unnamed)",
        ),
        Column(
            "mach",
            pa.float64(),
            True,
            "1",
            "1, the condition's Mach number; a matched condition: the flutter speed over a(h) (null: no crossing)",
            "the condition's Mach number; at an envelope altitude (a matched condition) the flutter speed over the "
            "ISA speed of sound a(h), null without a crossing",
        ),
        Column(
            "density_kg_m3",
            pa.float64(),
            False,
            "kg/m^3",
            "kg/m^3, the condition's air density",
            "the condition's air density (given, or the ISA density at its `altitude_m`)",
        ),
        Column(
            "altitude_m",
            pa.float64(),
            True,
            "m",
            "m, the ISA altitude of the condition (null: given by its density)",
            "the condition's ISA altitude; null when it was given by its density",
        ),
        Column(
            "matched",
            pa.bool_(),
            True,
            "-",
            "- (matched conditions: true when the flutter Mach lies in the database's Mach range, false when below "
            "it, where Q is held at the lowest Mach; null for fixed-Mach conditions or without a crossing)",
            "matched conditions: true when the flutter Mach number lies within the database's Mach numbers, false "
            "when below the lowest (Q is held at the lowest Mach there); null at fixed-Mach conditions and without "
            "a crossing",
        ),
        Column(
            "flutter_speed_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s, true airspeed of the lowest zero crossing of a root's damping (null: none in the range)",
            "true airspeed of the lowest zero crossing of any root's damping in the speed range, refined between "
            "the speed points; null when no root goes unstable in the range",
        ),
        Column(
            "flutter_eas_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s, the flutter speed as equivalent airspeed, V_f sqrt(rho / 1.225)",
            "the same as equivalent airspeed, V_f sqrt(rho / 1.225)",
        ),
        Column(
            "flutter_frequency_hz",
            pa.float64(),
            True,
            "Hz",
            "Hz, frequency of the root at the crossing",
            "the unstable root's frequency there (0 for a real root: a divergence)",
        ),
        Column(
            "flutter_k",
            pa.float64(),
            True,
            "1",
            "1, reduced frequency omega c_ref / (2 V) at the crossing",
            "its reduced frequency omega c_ref / (2V)",
        ),
        Column(
            "mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode (as in frequencies.parquet) the unstable root starts from at the lowest speed",
            "the 1-based coupled mode (as numbered in frequencies.parquet, rigid-body modes first) the unstable "
            "root starts from at the lowest speed",
        ),
        Column(
            "label",
            _dictionary(),
            True,
            "-",
            "- (that mode's label in frequencies.parquet; null: none)",
            "that mode's label in frequencies.parquet (`midwing mk84 pitch`, `wing torsion 1`, ...); null when the "
            "mode is not identified",
        ),
        Column(
            "crossing",
            _dictionary(pa.int8()),
            True,
            "-",
            "- (hard: stays unstable to the end of the range; hump: stable again within it; initial: unstable at "
            "the lowest speed)",
            "`hard`: unstable to the end of the range; `hump`: stable again within it (a hump mode); `initial`: "
            "already unstable at the lowest speed (`flutter_speed_m_s` is then the lowest speed)",
        ),
        Column(
            "cleared",
            pa.bool_(),
            True,
            "-",
            "- (true: no crossing below the condition's clearance speed; null: no clearance speed in the config)",
            "true when no crossing lies below the condition's clearance speed (no crossing in the range included); "
            "false when one does; null when the condition has no clearance speed (envelope altitudes: their verdict "
            "is in boundary.parquet) or the row failed",
        ),
        Column(
            "margin_percent",
            pa.float64(),
            True,
            "%",
            "% ((V_f / V_clearance - 1) x 100; null without a crossing or a clearance speed)",
            "(V_f / V_clearance - 1) x 100 with the condition's clearance speed: negative when not cleared; null "
            "without a crossing or a clearance speed",
        ),
        Column(
            "limit_eas_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s EAS, the envelope's limit speed V_L at this altitude (matched conditions)",
            "envelope altitudes: the limit speed V_L (or V_D) there, EAS; null at fixed conditions",
        ),
        Column(
            "min_damping",
            pa.float64(),
            True,
            "1",
            "1, damping coefficient -g of the least-damped elastic root at speeds up to V_L (matched)",
            "envelope altitudes: the damping coefficient -g (positive: damped) of the least-damped elastic root the "
            "air loads, at speeds up to V_L (the speed points and V_L itself)",
        ),
        Column(
            "min_damping_mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode that root starts from",
            "the 1-based coupled mode that root starts from",
        ),
        Column(
            "min_damping_label",
            _dictionary(),
            True,
            "-",
            "- (its label; null: none)",
            "its label; null: not identified",
        ),
        Column(
            "min_damping_speed_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s TAS, where that root is least damped (at or below V_L)",
            "the true airspeed where it is least damped",
        ),
        Column(
            "min_damping_mechanism",
            pa.string(),
            True,
            "-",
            "- (that root's motion in words, at the speed point nearest below)",
            "that root's motion in words (as `mechanism`), at the speed point nearest below",
        ),
        Column(
            "critical_damping",
            pa.float64(),
            True,
            "1",
            "1, the least damping coefficient -g up to V_L of the critical roots (whose damping falls by more than "
            "[envelope] critical_rise_g between the lowest speed and V_L, or crossing zero in the range); null: no "
            "critical root",
            "envelope altitudes: the least damping coefficient up to V_L of the *critical* roots (those whose "
            "damping falls by more than `[envelope] critical_rise_g` between the lowest speed solved and V_L, or "
            "that cross zero in the range); null: no critical root",
        ),
        Column(
            "critical_damping_mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode of that root",
            "the 1-based coupled mode of that root",
        ),
        Column(
            "mechanism",
            pa.string(),
            True,
            "-",
            "- (the flutter eigenvector in words: its modes with their shares, store energy, frequency)",
            "the flutter eigenvector in words: `wing bending 1 (61 %) + mode 5 ~ midwing gbu31 pitch (30 %) [88 % "
            "store energy in midwing gbu31], coalescence at 4.85 Hz` (sweep/flutter/mechanism.py); null without a "
            "crossing",
        ),
        Column(
            "mechanism_modes",
            pa.list_(pa.int16()),
            True,
            "-",
            "1-based coupled modes taking part in the flutter eigenvector (largest share first)",
            "the 1-based coupled modes taking part (a share of at least 5 %, largest first, until 90 % is named)",
        ),
        Column(
            "mechanism_shares",
            pa.list_(pa.float64()),
            True,
            "%",
            "% (each one's share |q_i|^2 / |q|^2 of the eigenvector's kinetic energy)",
            "each one's share of the eigenvector's kinetic energy, \\|q_i\\|^2 / \\|q\\|^2 (the coupled modes are "
            "mass-normalised, so the shares are exact)",
        ),
        Column(
            "mechanism_resembles",
            pa.list_(pa.string()),
            True,
            "-",
            "- (what each is: its label, else 'mode N ~ <candidate reference>')",
            "what each one is: its label, else `mode N ~ <candidate>` (the clean aircraft mode or store clamped "
            "mode it resembles most, frequencies.parquet's `candidate`)",
        ),
        Column(
            "mechanism_macs",
            pa.list_(pa.float64()),
            True,
            "1",
            "1 (the MAC of each one with its label or candidate; NaN: none)",
            "the MAC of each one with its label or candidate (NaN: none)",
        ),
        Column(
            "store_energy_percent",
            pa.float64(),
            True,
            "%",
            "% (share of the flutter motion's kinetic energy in the stores, sum_i share_i e_i)",
            "the flutter motion's kinetic energy in the stores, sum_i share_i e_i (e_i: mode i's own store share, "
            "frequencies.parquet's `store_energy_fraction`; the modes' cross terms in the stores' mass are "
            "neglected)",
        ),
        Column(
            "dominant_station",
            _dictionary(),
            True,
            "-",
            "- (the station whose store holds most of it)",
            "the station whose store holds most of it (that of the participating mode with the largest share_i "
            "e_i); null: no store energy",
        ),
        Column(
            "dominant_store",
            _dictionary(),
            True,
            "-",
            "- (the store there)",
            "the store the loading carries there",
        ),
        Column(
            "unconverged_points",
            pa.int32(),
            True,
            "-",
            "- (root-speed points whose p-k iteration did not meet its tolerance)",
            "(root, speed) points whose p-k iteration did not meet its tolerance (typically heavily damped roots at "
            "high speed; the crossing is refined separately); null when the row failed",
        ),
        Column(
            "status",
            pa.string(),
            False,
            "-",
            "- (ok, or failed (why))",
            "`ok`, or `failed (coupling: ...)` / `failed (flutter: ...)`: the loading could not be solved (every "
            "column from `flutter_speed_m_s` on is then null); the run goes on",
        ),
    ),
    flutter=True,
)

CLEARANCE = Table(
    "clearance",
    (
        Column(
            "config_id",
            pa.string(),
            False,
            "-",
            "-",
            "the loading",
        ),
        Column(
            "cleared",
            pa.bool_(),
            True,
            "-",
            "- (true: cleared in every case, at every flight condition and envelope altitude, by every criterion; "
            "false: not cleared by one; null: no verdict in one (failed, or no clearance speed) and not cleared in "
            "none)",
            "true: cleared in every case, at every condition and envelope altitude, by every criterion; false: not "
            "cleared by one; null: no verdict in one (failed, or no clearance speed) and not cleared in none",
        ),
        Column(
            "failed_criteria",
            _dictionary(pa.int8()),
            True,
            "-",
            "- (which failed: speed margin (envelope), damping (envelope), clearance speed (fixed conditions); "
            "comma-separated; null: none failed)",
            "which criteria failed, comma-separated: `speed margin` (the envelope's), `damping` (the envelope's), "
            "`clearance speed` (a fixed condition's); null when none failed",
        ),
        Column(
            "margin_percent",
            pa.float64(),
            True,
            "%",
            "% (the smallest over the judged rows: (V_f / V_clearance - 1) x 100 at a fixed condition, (V_f,EAS / "
            "V_req,EAS - 1) x 100 at an envelope altitude; null: no crossing in the range at any judged row)",
            "the smallest margin over the judged rows: (V_f / V_clearance - 1) x 100 at a fixed condition, (V_f,EAS "
            "/ V_req,EAS - 1) x 100 at an envelope altitude (V_req: the enlarged envelope there, boundary.parquet); "
            "null when no judged row has a crossing in the range",
        ),
        Column(
            "limit_margin_percent",
            pa.float64(),
            True,
            "%",
            "% (the critical row's (V_f,EAS / V_L,EAS - 1) x 100: the margin over the limit speed, to compare with "
            "the criterion's; envelope rows only)",
            "the critical row's margin over the limit speed, (V_f,EAS / V_L,EAS - 1) x 100, to compare with the "
            "criterion's 15 %; envelope rows only",
        ),
        Column(
            "flutter_speed_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s TAS (of the critical row: smallest margin, else lowest flutter speed; null: no crossing)",
            "the critical row's flutter speed (true airspeed); null: no crossing in the range anywhere",
        ),
        Column(
            "flutter_eas_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s EAS (of the critical row)",
            "the same, EAS",
        ),
        Column(
            "flutter_frequency_hz",
            pa.float64(),
            True,
            "Hz",
            "Hz (of the critical row)",
            "the critical row's flutter frequency",
        ),
        Column(
            "critical_case",
            _dictionary(pa.int8()),
            True,
            "-",
            "- (of the critical row)",
            "the critical row's case; null without a crossing",
        ),
        Column(
            "critical_condition",
            _dictionary(pa.int16()),
            True,
            "-",
            "- (of the critical row)",
            "the critical row's flight condition (`matched ISA 3000 m` for an envelope altitude); null without a "
            "crossing",
        ),
        Column(
            "governing_altitude_m",
            pa.float64(),
            True,
            "m",
            "m (the critical row's altitude; null: a condition given by its density)",
            "the critical row's altitude (null: a condition given by its density)",
        ),
        Column(
            "governing_mach",
            pa.float64(),
            True,
            "1",
            "1 (the critical row's Mach number: matched, the flutter speed over a(h))",
            "the critical row's Mach number (matched: the flutter speed over a(h))",
        ),
        Column(
            "critical_mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode that goes unstable in the critical row",
            "the 1-based coupled mode that goes unstable in the critical row",
        ),
        Column(
            "critical_label",
            _dictionary(),
            True,
            "-",
            "- (its label in frequencies.parquet; null: none)",
            "its label in frequencies.parquet; null: not identified",
        ),
        Column(
            "crossing",
            _dictionary(pa.int8()),
            True,
            "-",
            "- (hard, hump or initial, of the critical row)",
            "`hard`, `hump` or `initial`, of the critical row",
        ),
        Column(
            "mechanism",
            pa.string(),
            True,
            "-",
            "- (the critical row's flutter mechanism in words)",
            "the critical row's flutter mechanism in words (flutter.parquet's `mechanism`)",
        ),
        Column(
            "min_damping",
            pa.float64(),
            True,
            "1",
            "1 (damping coefficient -g of the least-damped elastic root at speeds up to V_L, over the envelope "
            "altitudes and cases)",
            "the least damping coefficient -g of any elastic root the air loads, at speeds up to V_L, over the "
            "envelope altitudes and cases",
        ),
        Column(
            "min_damping_mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode of that root",
            "its 1-based coupled mode",
        ),
        Column(
            "min_damping_label",
            _dictionary(),
            True,
            "-",
            "- (its label; null: none)",
            "its label; null: not identified",
        ),
        Column(
            "min_damping_case",
            _dictionary(pa.int8()),
            True,
            "-",
            "- (where)",
            "the case where it is least damped",
        ),
        Column(
            "min_damping_altitude_m",
            pa.float64(),
            True,
            "m",
            "m (where)",
            "the envelope altitude where it is least damped",
        ),
        Column(
            "critical_damping",
            pa.float64(),
            True,
            "1",
            "1 (the least damping coefficient of the critical roots up to V_L; null: none)",
            "the least damping coefficient up to V_L of the critical roots (flutter.parquet's `critical_damping`), "
            "over the envelope altitudes and cases; the damping criterion compares it with `[envelope] damping_g`",
        ),
        Column(
            "solved",
            pa.int32(),
            False,
            "-",
            "- (rows of flutter.parquet: cases x conditions)",
            "rows of flutter.parquet of this loading (cases x conditions)",
        ),
        Column(
            "failed",
            pa.int32(),
            False,
            "-",
            "- (of them, rows whose status is not ok)",
            "of them, rows whose `status` is not `ok`",
        ),
    ),
    flutter=True,
)

BOUNDARY = Table(
    "boundary",
    (
        Column(
            "config_id",
            pa.string(),
            False,
            "-",
            "-",
            "the loading",
        ),
        Column(
            "case",
            _dictionary(pa.int8()),
            False,
            "-",
            "-",
            "the boundary-condition case",
        ),
        Column(
            "altitude_m",
            pa.float64(),
            False,
            "m",
            "m (the envelope altitude, ISA)",
            "the envelope altitude (ISA, geopotential)",
        ),
        Column(
            "condition",
            _dictionary(pa.int16()),
            False,
            "-",
            "- (its matched condition in flutter.parquet)",
            "its matched condition in flutter.parquet (`matched ISA 3000 m`)",
        ),
        Column(
            "criterion",
            _dictionary(pa.int8()),
            False,
            "-",
            "- ([envelope] criterion: mil-a-8870c, far-25.629, none)",
            "`[envelope] criterion`",
        ),
        Column(
            "damping_required",
            pa.float64(),
            True,
            "1",
            "1 (the damping coefficient every critical root must keep up to V_L; null: not required)",
            "`[envelope] damping_g`, the damping coefficient every critical root must keep up to V_L; null: not "
            "required",
        ),
        Column(
            "limit_eas_m_s",
            pa.float64(),
            False,
            "m/s",
            "m/s EAS (the limit speed V_L, or V_D, there)",
            "V_L (or V_D) there, EAS",
        ),
        Column(
            "limit_mach",
            pa.float64(),
            False,
            "1",
            "1 (the same as a Mach number)",
            "the same as a Mach number",
        ),
        Column(
            "required_eas_m_s",
            pa.float64(),
            False,
            "m/s",
            "m/s EAS (the enlarged envelope there: the criterion's margin at constant altitude and at constant Mach)",
            "V_req, the enlarged envelope there, EAS",
        ),
        Column(
            "governed_by",
            _dictionary(pa.int16()),
            False,
            "-",
            "- (constant altitude, or constant Mach M of a higher envelope point)",
            "`constant altitude`, or `constant Mach M` (the Mach number of the higher envelope point whose "
            "enlargement sets V_req)",
        ),
        Column(
            "flutter_speed_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s TAS (the matched flutter speed; null: no crossing in the range)",
            "the matched flutter speed, TAS; null: no crossing in the range",
        ),
        Column(
            "flutter_eas_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s EAS",
            "the same, EAS",
        ),
        Column(
            "flutter_mach",
            pa.float64(),
            True,
            "1",
            "1 (the flutter speed over a(h))",
            "the flutter Mach number, V_f / a(h)",
        ),
        Column(
            "flutter_frequency_hz",
            pa.float64(),
            True,
            "Hz",
            "Hz",
            "the flutter frequency",
        ),
        Column(
            "matched",
            pa.bool_(),
            True,
            "-",
            "- (false: the flutter Mach lies below the database's lowest, where Q is held there)",
            "false: the flutter Mach lies below the database's lowest Mach number (Q held there)",
        ),
        Column(
            "mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode that goes unstable",
            "the 1-based coupled mode that goes unstable",
        ),
        Column(
            "label",
            _dictionary(),
            True,
            "-",
            "- (its label; null: none)",
            "its label; null: not identified",
        ),
        Column(
            "crossing",
            _dictionary(pa.int8()),
            True,
            "-",
            "- (hard, hump, initial)",
            "`hard`, `hump`, `initial`",
        ),
        Column(
            "mechanism",
            pa.string(),
            True,
            "-",
            "- (the flutter mechanism in words)",
            "the flutter mechanism in words",
        ),
        Column(
            "margin_percent",
            pa.float64(),
            True,
            "%",
            "% ((V_f,EAS / V_req,EAS - 1) x 100; null: no crossing in the range)",
            "(V_f,EAS / V_req,EAS - 1) x 100; negative: the speed margin fails; null: no crossing in the range",
        ),
        Column(
            "limit_margin_percent",
            pa.float64(),
            True,
            "%",
            "% ((V_f,EAS / V_L,EAS - 1) x 100)",
            "(V_f,EAS / V_L,EAS - 1) x 100",
        ),
        Column(
            "speed_cleared",
            pa.bool_(),
            True,
            "-",
            "- (no crossing below the enlarged envelope; null: criterion none or failed)",
            "no crossing below V_req (none in the range included); null with criterion `none` or a failed row",
        ),
        Column(
            "min_damping",
            pa.float64(),
            True,
            "1",
            "1 (damping coefficient -g of the least-damped elastic root up to V_L)",
            "as in flutter.parquet",
        ),
        Column(
            "min_damping_mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode",
            "as in flutter.parquet",
        ),
        Column(
            "min_damping_label",
            _dictionary(),
            True,
            "-",
            "- (its label)",
            "as in flutter.parquet",
        ),
        Column(
            "critical_damping",
            pa.float64(),
            True,
            "1",
            "1 (the least damping coefficient of the critical roots up to V_L; null: none)",
            "as in flutter.parquet",
        ),
        Column(
            "critical_damping_mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode of that root",
            "as in flutter.parquet",
        ),
        Column(
            "damping_cleared",
            pa.bool_(),
            True,
            "-",
            "- (every critical root at least the criterion's damping_g up to V_L; null: not required)",
            "every critical root keeps at least `damping_required` at all speeds up to V_L (true also when there is "
            "no critical root); null when the criterion requires no damping",
        ),
        Column(
            "cleared",
            pa.bool_(),
            True,
            "-",
            "- (speed margin and damping)",
            "speed margin and damping both hold",
        ),
        Column(
            "status",
            pa.string(),
            False,
            "-",
            "- (ok, or failed (why))",
            "`ok`, or the row's failure",
        ),
    ),
    flutter=True,
    envelope=True,
)


FLUTTER_AUDIT = Table(
    "flutter_audit",
    (
        Column("config_id", pa.string(), False, "-", "-", "the loading"),
        Column("case", pa.string(), False, "-", "-", "the boundary-condition case"),
        Column("condition", pa.string(), False, "-", "- (the flight condition)", "the flight condition"),
        Column(
            "reason",
            pa.string(),
            False,
            "-",
            "- (clean, heaviest or sample, as in audit.parquet)",
            "`clean`, `heaviest` or `sample`, as in audit.parquet",
        ),
        Column(
            "flutter_speed_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s (the run's: coupled modes, Q_c = X_A^T Q_FM X_A, batched p-k; as in flutter.parquet; null: no "
            "crossing in the range)",
            "the run's flutter speed (as in flutter.parquet); null: no crossing in the range",
        ),
        Column(
            "direct_flutter_speed_m_s",
            pa.float64(),
            True,
            "m/s",
            "m/s (the direct solution: full-size FE modes of the loading, a fresh GAF of them, the per-loading p-k "
            "loop)",
            "the direct solution's; null: no crossing in the range",
        ),
        Column(
            "error_percent",
            pa.float64(),
            True,
            "%",
            "% ((flutter_speed_m_s / direct_flutter_speed_m_s - 1) x 100; null when either has no crossing)",
            "(flutter_speed_m_s / direct_flutter_speed_m_s - 1) x 100; null when either has no crossing",
        ),
        Column("flutter_frequency_hz", pa.float64(), True, "Hz", "Hz (the run's)", "the run's flutter frequency"),
        Column(
            "direct_flutter_frequency_hz",
            pa.float64(),
            True,
            "Hz",
            "Hz (the direct solution's)",
            "the direct solution's",
        ),
        Column(
            "mode",
            pa.int16(),
            True,
            "-",
            "1-based coupled mode that goes unstable (the run's)",
            "1-based coupled mode that goes unstable (the run's)",
        ),
        Column(
            "direct_mode",
            pa.int16(),
            True,
            "-",
            "1-based direct mode that goes unstable",
            "1-based direct mode that goes unstable",
        ),
        Column(
            "crossing",
            pa.string(),
            True,
            "-",
            "- (the run's: hard, hump, initial)",
            "the run's `hard`, `hump` or `initial`",
        ),
        Column("direct_crossing", pa.string(), True, "-", "- (the direct solution's)", "the direct solution's"),
        Column(
            "status",
            pa.string(),
            False,
            "-",
            "- (ok; or why the pair does not compare: a crossing in one solution only, a failure)",
            "`ok`; `crossing in one solution only`; or the run's `failed (...)`",
        ),
    ),
    flutter=True,
)

VG = Table(
    "vg",
    (
        Column("config_id", pa.string(), False, "-", "-", "the loading"),
        Column("case", pa.string(), False, "-", "-", "the boundary-condition case"),
        Column(
            "condition",
            pa.string(),
            False,
            "-",
            "- (the flight condition, as in flutter.parquet)",
            "the flight condition, as in flutter.parquet",
        ),
        Column(
            "reason",
            pa.string(),
            False,
            "-",
            "- (why the loading is here: clean, heaviest, sample (the audit's loadings), critical (smallest margin, "
            "else lowest flutter speed))",
            "`clean`, `heaviest`, `sample` (the audit's loadings), `critical` (the case's most critical) or `least "
            "cleared` (the next in clearance order)",
        ),
        Column(
            "root",
            pa.int16(),
            False,
            "-",
            "1-based coupled mode the root starts from at the lowest speed",
            "the 1-based coupled mode the root starts from",
        ),
        Column("label", pa.string(), True, "-", "- (that mode's label; null: none)", "that mode's label"),
        Column("speed_m_s", pa.float64(), False, "m/s", "m/s, true airspeed", "true airspeed"),
        Column(
            "damping_g",
            pa.float64(),
            False,
            "1",
            "1, g = 2 Re(p) / Im(p) (a real root: Re(p) c_ref / V); > 0 unstable",
            "g = 2 Re(p) / Im(p); for a real root Re(p) c_ref / V; > 0 unstable",
        ),
        Column("frequency_hz", pa.float64(), False, "Hz", "Hz (0 for a real root)", "0 for a real root"),
        Column(
            "k",
            pa.float64(),
            False,
            "1",
            "1, reduced frequency omega c_ref / (2 V)",
            "reduced frequency omega c_ref / (2V)",
        ),
        Column(
            "converged",
            pa.bool_(),
            False,
            "-",
            "- (the p-k iteration met its tolerance)",
            "the p-k iteration met its tolerance",
        ),
    ),
    flutter=True,
)

VIOLATIONS = Table(
    "violations",
    (
        Column("check", _dictionary(), False, "-", "- (the check's name in the config)", "the check's name"),
        Column("type", _dictionary(), False, "-", "- (ratio_band, separation or min_frequency)", "its type"),
        Column("case", _dictionary(), False, "-", "-", "the case"),
        Column("config_id", pa.string(), False, "-", "-", "the loading"),
        Column(
            "label",
            pa.string(),
            False,
            "-",
            "- (the mode judged: numerator, store mode or the labelled mode)",
            "the mode judged: numerator, store mode or the labelled mode",
        ),
        Column(
            "reference_label",
            pa.string(),
            True,
            "-",
            "- (denominator or reference mode; null for min_frequency)",
            "denominator or reference mode; null for min_frequency",
        ),
        Column("frequency_hz", pa.float64(), False, "Hz", "Hz (of label)", "of label"),
        Column("reference_frequency_hz", pa.float64(), True, "Hz", "Hz (of reference_label)", "of reference_label"),
        Column(
            "value",
            pa.float64(),
            False,
            "-",
            "the unit column: 1 (frequency ratio), % (separation from the reference) or Hz",
            "in the unit column: 1 (frequency ratio), % (separation from the reference), Hz, or m/s (flutter)",
        ),
        Column("limit", pa.float64(), False, "-", "the unit column", "in the unit column"),
        Column(
            "margin",
            pa.float64(),
            False,
            "-",
            "the unit column (negative: by how much the limit is missed)",
            "in the unit column; negative: by how much the limit is missed",
        ),
        Column("unit", _dictionary(), False, "-", "-", "the unit of value, limit and margin"),
    ),
)

#: every result table a run writes, in the order the command line lists them
TABLES: tuple[Table, ...] = (
    FREQUENCIES,
    CONFIGURATIONS,
    AUDIT,
    FLUTTER,
    CLEARANCE,
    BOUNDARY,
    FLUTTER_AUDIT,
    VG,
    VIOLATIONS,
)


def table(name: str) -> Table:
    """The result table ``name`` ("frequencies", "flutter", ...)."""
    return next(t for t in TABLES if t.name == name)


def written_tables(flutter: bool, envelope: bool = False) -> list[str]:
    """The files a run writes: every table, the flutter ones only with ``[flutter]``, the
    envelope's (boundary.parquet) only with an ``[envelope]`` too."""
    return [t.file for t in TABLES if (flutter or not t.flutter) and (envelope or not t.envelope)]


FREQUENCY_UNITS = FREQUENCIES.units()
AUDIT_UNITS = AUDIT.units()
FLUTTER_UNITS = FLUTTER.units()
VG_UNITS = VG.units()
CLEARANCE_UNITS = CLEARANCE.units()
BOUNDARY_UNITS = BOUNDARY.units()
FLUTTER_AUDIT_UNITS = FLUTTER_AUDIT.units()
VIOLATION_UNITS = VIOLATIONS.units()


def frequency_schema() -> pa.Schema:
    return FREQUENCIES.schema()


def _dict_array(values_idx: np.ndarray, dictionary: list, index_type, mask=None) -> pa.DictionaryArray:
    idx = pa.array(values_idx, type=index_type, mask=mask)
    return pa.DictionaryArray.from_arrays(idx, pa.array(dictionary, type=pa.string()))


def frequency_table(config_ids: list[str], case: str, modes, references, station_names, keep: np.ndarray) -> pa.Table:
    """Long table of one batch: one row per (configuration, mode) where ``keep``
    (B, m) is True.  ``modes`` is the batch's :class:`~sweep.modes.coupling.BatchModes`
    (its ``label`` and ``station_max`` are indices, -1: none); ``references`` the
    coupler's :class:`~sweep.entities.ModeRef` s, ``station_names`` its stations."""
    rows, cols = np.nonzero(keep)
    n = rows.size
    lab = modes.label[rows, cols]
    none = lab < 0
    li = np.maximum(lab, 0).astype(np.int32)
    refs = list(references)
    kinds = ["rigid", "clean", "store"]
    kind_of = np.array([kinds.index(r.kind) for r in refs] or [0], dtype=np.int8)
    stations = list(station_names)
    st_of = np.array([stations.index(r.station) if r.station is not None else -1 for r in refs] or [-1], dtype=np.int16)
    stores = sorted({r.store for r in refs if r.store is not None})
    sto_of = np.array([stores.index(r.store) if r.store is not None else -1 for r in refs] or [-1], dtype=np.int32)
    sm = modes.station_max[rows, cols]
    cand = modes.candidate[rows, cols]
    texts = [r.text for r in refs] or [""]
    arrays = [
        pa.array(np.asarray(config_ids, dtype=object)[rows], type=pa.string()),
        _dict_array(np.zeros(n, dtype=np.int8), [case], pa.int8()),
        pa.array((cols + 1).astype(np.int16)),
        pa.array(modes.frequency_hz[rows, cols]),
        pa.array(modes.generalized_mass[rows, cols], mask=~np.isfinite(modes.generalized_mass[rows, cols])),
        _dict_array(li, texts, pa.int32(), mask=none),
        _dict_array(kind_of[li], kinds, pa.int8(), mask=none),
        _dict_array(np.maximum(st_of[li], 0), stations or [""], pa.int16(), mask=none | (st_of[li] < 0)),
        _dict_array(np.maximum(sto_of[li], 0), stores or [""], pa.int32(), mask=none | (sto_of[li] < 0)),
        pa.array(modes.label_mac[rows, cols], mask=none),
        _dict_array(np.maximum(cand, 0).astype(np.int32), texts, pa.int32(), mask=cand < 0),
        pa.array(modes.candidate_mac[rows, cols], mask=cand < 0),
        pa.array(modes.store_energy_fraction[rows, cols]),
        _dict_array(np.maximum(sm, 0).astype(np.int16), stations or [""], pa.int16(), mask=sm < 0),
    ]
    return pa.Table.from_arrays(arrays, schema=frequency_schema())


def configurations_schema(stations: list[str], with_status: bool = False, with_mirrors: bool = False) -> pa.Schema:
    base = {c.name: c for c in CONFIGURATIONS.columns}
    units = CONFIGURATIONS.units()
    units.update({s: STATION_COLUMN.units for s in stations})
    columns = [base["config_id"]] + [replace(STATION_COLUMN, name=s) for s in stations]
    columns += [base["total_store_mass_kg"], base["store_count"]]
    if with_status:
        columns.append(base["status"])
    if with_mirrors:
        columns.append(base["mirror_of"])
    return _schema(tuple(columns), units, CONFIGURATIONS.name)


def configurations_table(
    stations, choices, batch: np.ndarray, ids, masses, counts, status=None, mirror_of=None
) -> pa.Table:
    """Rows of a batch of loadings: ``batch`` (b, S) indices into ``choices[s]``."""
    arrays = [pa.array(list(ids), type=pa.string())]
    for s, ch in enumerate(choices):
        arrays.append(_dict_array(batch[:, s].astype(np.int16), list(ch), pa.int16()))
    arrays += [pa.array(np.asarray(masses, dtype=float)), pa.array(np.asarray(counts).astype(np.int16))]
    if status is not None:
        arrays.append(pa.array(list(status), type=pa.string()))
    if mirror_of is not None:
        arrays.append(pa.array(list(mirror_of), type=pa.string()))
    return pa.Table.from_arrays(
        arrays, schema=configurations_schema(list(stations), status is not None, mirror_of is not None)
    )


def _text_meta(metadata: dict[str, str] | None) -> dict[str, str]:
    return dict(metadata or {})


def audit_table(rows: list[dict], metadata: dict[str, str] | None = None) -> pa.Table:
    schema = AUDIT.schema(_text_meta(metadata))
    return pa.Table.from_pydict({n: [r[n] for r in rows] for n in AUDIT.names}, schema=schema)


def flutter_schema(meta: dict | None = None) -> pa.Schema:
    """flutter.parquet: one row per (loading, case, flight condition) solved for flutter;
    ``meta`` (the [flutter] settings) goes into the schema metadata as ``sweep.flutter``."""
    return FLUTTER.schema({"sweep.flutter": json.dumps(meta)} if meta else None)


def flutter_table(rows: list[dict], case: str, meta: dict | None = None) -> pa.Table:
    """The flutter rows of one task (dicts with the columns of flutter.parquet but case)."""
    schema = flutter_schema(meta)
    cols: dict = {n: [r[n] for r in rows] for n in FLUTTER.names if n != "case"}
    arrays = []
    for f in schema:
        if f.name == "case":
            arrays.append(_dict_array(np.zeros(len(rows), dtype=np.int8), [case], pa.int8()))
        elif pa.types.is_dictionary(f.type):
            arrays.append(pa.array(cols[f.name], type=pa.string()).dictionary_encode().cast(f.type))
        else:
            arrays.append(pa.array(cols[f.name], type=f.type))
    return pa.Table.from_arrays(arrays, schema=schema)


def vg_table(rows: list[dict]) -> pa.Table:
    """vg.parquet: the V-g-f curves of chosen loadings, one row per (loading, case, root, speed)."""
    return pa.Table.from_pydict({n: [r[n] for r in rows] for n in VG.names}, schema=VG.schema())


def _column_array(col, typ) -> pa.Array:
    """One column of a DataFrame as an Arrow array of type ``typ``: NaN, NA and None are
    null; text is taken as it is (dictionary columns encoded in the order of first
    appearance), booleans and integers as such, the rest as float64.  Column-wise (what
    :func:`clearance_table` and :func:`boundary_table` write, one row per loading)."""
    import pandas as pd

    col = pd.Series(col).reset_index(drop=True)
    missing = col.isna().to_numpy(dtype=bool)
    if pa.types.is_dictionary(typ) or pa.types.is_string(typ):
        vals = col.astype(object).where(~missing, None).to_numpy(dtype=object)
        if pd.api.types.infer_dtype(vals, skipna=True) not in ("string", "empty"):
            vals = np.array([None if v is None else str(v) for v in vals], dtype=object)
        text = pa.array(vals, type=pa.string(), from_pandas=True)
        return text.dictionary_encode().cast(typ) if pa.types.is_dictionary(typ) else text
    if pa.types.is_boolean(typ):
        vals = col.astype(object).where(~missing, False).to_numpy(dtype=bool)
        return pa.array(vals, type=typ, mask=missing if missing.any() else None)
    if pa.types.is_integer(typ):
        vals = pd.to_numeric(col.astype(object).where(~missing, 0)).to_numpy(dtype=np.int64)
        return pa.array(vals, mask=missing if missing.any() else None).cast(typ)
    vals = pd.to_numeric(col.astype(object).where(~missing, np.nan)).to_numpy(dtype=float)
    return pa.array(vals, type=typ, mask=missing if missing.any() else None)


def clearance_table(df) -> pa.Table:
    """clearance.parquet: one row per loading solved for flutter (the columns of
    :data:`CLEARANCE`, from :func:`sweep.flutter.clearance.clearance`)."""
    return pa.Table.from_arrays(
        [_column_array(df[c.name], c.type) for c in CLEARANCE.columns], schema=CLEARANCE.schema()
    )


def boundary_table(df) -> pa.Table:
    """boundary.parquet: one row per (loading, case, envelope altitude) (the columns of
    :data:`BOUNDARY`, from :func:`sweep.flutter.clearance.boundary`)."""
    return pa.Table.from_arrays([_column_array(df[c.name], c.type) for c in BOUNDARY.columns], schema=BOUNDARY.schema())


def flutter_audit_table(rows: list[dict], metadata: dict[str, str] | None = None) -> pa.Table:
    """flutter_audit.parquet: the audited loadings' flutter, the run's against the direct
    solution, one row per (loading, case, condition)."""
    schema = FLUTTER_AUDIT.schema(_text_meta(metadata))
    return pa.Table.from_pydict({n: [r[n] for r in rows] for n in FLUTTER_AUDIT.names}, schema=schema)


def read_audit(path: str | Path) -> tuple[list[dict], dict[str, str]]:
    """The rows of an audit.parquet and its schema metadata (text); its page
    checksums verified (a damaged file raises)."""
    t = read_table(path)
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    cols = t.to_pydict()
    names = list(cols)
    return [dict(zip(names, vals)) for vals in zip(*cols.values())], meta


COMPRESSION = "zstd"
#: CRC-32 of every data and dictionary page, verified by :func:`read_table` and :func:`read_part`
PAGE_CHECKSUMS = True


def write_table(table: pa.Table, path: str | Path) -> Path:
    """Write one Parquet file atomically."""
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression=COMPRESSION, write_page_checksum=PAGE_CHECKSUMS)
    return Path(path)


def parquet_bytes(table: pa.Table) -> bytes:
    """The bytes of the Parquet file :func:`write_table` would write (a worker
    encodes its part; whoever writes the file writes these bytes)."""
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression=COMPRESSION, write_page_checksum=PAGE_CHECKSUMS)
    return sink.getvalue().to_pybytes()


class StreamWriter:
    """Append batches to one Parquet file; it appears under its real name only
    on :meth:`close` (atomic), after its footer has been read back and holds
    every row written.  Use as a context manager; on an exception the partial
    file is removed."""

    def __init__(self, path: str | Path, schema: pa.Schema):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = temporary_name(self.path)
        self.writer = pq.ParquetWriter(self.tmp, schema, compression=COMPRESSION, write_page_checksum=PAGE_CHECKSUMS)
        self.rows = 0

    def write(self, table: pa.Table) -> None:
        if table.num_rows:
            self.writer.write_table(table)
            self.rows += table.num_rows

    def close(self) -> Path:
        try:
            self.writer.close()  # writes the footer: a full disk fails here
            written = pq.ParquetFile(self.tmp).metadata.num_rows
            if written != self.rows:
                raise OSError(f"{self.path}: {written} rows in the written file, {self.rows} were written to it")
            from sweep.io.dataset import replace

            replace(self.tmp, self.path)  # also over a partitioned folder of an earlier, larger run
        except BaseException:
            self.tmp.unlink(missing_ok=True)  # no temporary file survives a failure
            raise
        return self.path

    def abort(self) -> None:
        try:
            self.writer.close()
        finally:
            self.tmp.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


def conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """A part's table in the common schema of its merged table (dictionaries are
    per part: decoded and re-encoded against the common type)."""
    table = pa.Table.from_arrays([c.combine_chunks() for c in table.columns], schema=table.schema)
    return table.cast(schema) if not table.schema.equals(schema, check_metadata=False) else table


def read_table(path: str | Path) -> pa.Table:
    """A sweep Parquet file, its page checksums verified."""
    return pq.read_table(path, page_checksum_verification=True)


def read_part(data: bytes) -> pa.Table:
    """The table of a part file's bytes, its page checksums verified (any damage
    raises; pass only bytes whose whole-file hash has been checked: a damaged
    footer can make the Parquet reader misbehave, not only raise)."""
    return pq.read_table(pa.BufferReader(data), page_checksum_verification=True)


def metadata_of(table: pa.Table) -> dict[str, str]:
    """A table's schema metadata as text."""
    return {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}


def with_metadata(table: pa.Table, entries: dict[str, str]) -> pa.Table:
    """The table with ``entries`` added to its schema metadata."""
    meta = dict(table.schema.metadata or {})
    meta.update({k.encode(): v.encode() for k, v in entries.items()})
    return table.replace_schema_metadata(meta)


def distinct_config_ids(table: pa.Table) -> list[str]:
    """The configuration IDs that have at least one row in ``table``."""
    return pc.unique(table.column("config_id")).to_pylist()


@dataclass(frozen=True)
class KeySummary:
    """What the exactly-once check needs of one part: its rows, how many distinct
    keys they hold, the configuration IDs and the cases present."""

    rows: int
    distinct_keys: int
    config_ids: list[str]
    cases: list[str]


def key_summary(table: pa.Table, key: tuple[str, ...]) -> KeySummary:
    """Rows, distinct ``key`` tuples, configuration IDs and cases of a part's table
    (KeyError naming a key column the table does not have)."""
    missing = [k for k in key if k not in table.column_names]
    if missing:
        raise KeyError(f"no column {missing[0]!r} (columns: {', '.join(table.column_names)})")
    distinct = table.group_by(list(key)).aggregate([]).num_rows if table.num_rows else 0
    cases = pc.unique(table.column("case")).to_pylist() if "case" in table.column_names else []
    return KeySummary(table.num_rows, distinct, distinct_config_ids(table), [str(c) for c in cases])


def _swap_station(text, station_mirror: dict[str, str]):
    """A station name, or a label that starts with one ("left-inboard tank370-full
    pitch"), with the station replaced by its mirror station; other text unchanged."""
    if text is None:
        return None
    if text in station_mirror:
        return station_mirror[text]
    head, sep, rest = text.partition(" ")
    return station_mirror[head] + sep + rest if sep and head in station_mirror else text


def mirrored_table(
    table: pa.Table, copies: dict[str, str], station_mirror: dict[str, str], columns: tuple[str, ...]
) -> pa.Table:
    """The rows of the loadings in ``copies`` (config_id -> its mirror image's) as the
    mirror images' rows: the config_id replaced and, in ``columns`` (station names or
    labels that start with one), every station replaced by its mirror station.  For a
    mirror-symmetric aircraft a loading's mirror image has the same frequencies,
    generalized masses, energies and MACs, its store modes on the mirror stations."""
    ids = table.column("config_id")
    keep = pc.is_in(ids, value_set=pa.array(list(copies), type=pa.string()))
    t = table.filter(keep)
    t = t.set_column(
        t.schema.get_field_index("config_id"),
        t.schema.field("config_id"),
        pa.array([copies[c] for c in t.column("config_id").to_pylist()], type=pa.string()),
    )
    for name in columns:
        if name not in t.column_names:
            continue
        i = t.schema.get_field_index(name)
        col = t.column(i).combine_chunks()
        if pa.types.is_dictionary(col.type):
            d = pa.array([_swap_station(x, station_mirror) for x in col.dictionary.to_pylist()], type=pa.string())
            new = pa.DictionaryArray.from_arrays(col.indices, d)
        else:
            new = pa.array([_swap_station(x, station_mirror) for x in col.to_pylist()], type=col.type)
        t = t.set_column(i, t.schema.field(i), new)
    return t


def units_of(path: str | Path) -> dict:
    """Column -> units of a sweep Parquet table (a file or a dataset folder)."""
    from sweep.io.dataset import read_schema

    md = read_schema(path).metadata or {}
    return json.loads(md.get(b"sweep.units", b"{}"))


def violations_table(columns) -> pa.Table:
    """violations.parquet's table from a mapping (or DataFrame) of the columns of
    :data:`VIOLATIONS`, one row per violation."""
    arrays = []
    for c in VIOLATIONS.columns:
        if pa.types.is_floating(c.type):
            vals = np.asarray(columns[c.name], dtype=float)
            arrays.append(pa.array(vals, mask=np.isnan(vals) if c.nullable else None))
        else:  # text: None, NaN are null
            text = pa.array(np.asarray(columns[c.name], dtype=object), type=pa.string(), from_pandas=True)
            arrays.append(text.dictionary_encode() if pa.types.is_dictionary(c.type) else text)
    return pa.Table.from_arrays(arrays, schema=VIOLATIONS.schema())


def write_violations(columns, path: str | Path) -> Path:
    """Write violations.parquet atomically (:func:`violations_table`)."""
    return write_table(violations_table(columns), path)


def read_labelled(path: str | Path, case: str):
    """The identified rows of one case of frequencies.parquet: config_id (categorical),
    mode, label, label_kind, label_station, label_store, frequency_hz, label_mac."""
    import pandas as pd

    f = pd.read_parquet(
        path,
        columns=[
            "config_id",
            "mode",
            "label",
            "label_kind",
            "label_station",
            "label_store",
            "frequency_hz",
            "label_mac",
        ],
        filters=[("case", "==", case)],
        read_dictionary=["config_id"],
    )
    return f[f["label"].notna()].reset_index(drop=True)
