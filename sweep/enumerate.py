"""The loading space: which external-store loadings a sweep covers.

A *loading* assigns one option to every station: a store name or ``"empty"``.
The user lists the options of each station, states rules as plain sentences
(see :data:`RULE_FORMS` and docs/enumeration.md) and may name loadings to add
(``include``) or remove (``exclude``).  :func:`build_space` checks all of it
and returns a :class:`LoadingSpace`, which counts the admissible loadings
exactly and streams them as numpy index arrays.

Contract
    - every admissible loading is yielded exactly once, no other one;
    - admissible = one of the listed options on every station, every rule
      holds and the loading is not excluded; included loadings are added
      (once) whatever the rules and option lists say, if their stores fit;
    - the raw combinations are decoded from mixed-radix indices in numpy
      chunks and the rules are applied vectorised, so memory stays bounded
      by the batch size whatever the size of the space;
    - every fault in the user's input raises :class:`sweep.errors.InputError`
      with a one-line message naming the file, the key and the value.
"""

from __future__ import annotations

import bisect
import difflib
import hashlib
import itertools
import math
import re
from dataclasses import dataclass
from typing import Iterator, Mapping, Sequence

import numpy as np

from .errors import InputError

__all__ = ["EMPTY", "RULE_FORMS", "StoreInfo", "LoadingSpace", "build_space", "config_id"]

#: the option that means "nothing on this station"
EMPTY = "empty"
#: mass limits hold within this tolerance (kg), against float round-off
MASS_TOL_KG = 1e-6
#: the accepted rule sentences (A, B: store or family; S: station)
RULE_FORMS = (
    "never A [on S] with B [on S]",
    "A requires B [on S]",
    "S1, S2 and S3 carry the same store",
    "total store mass at most X kg",
    "at most N stores",
    "at most N A",
    "S at most X kg",
)
_CHUNK = 1 << 16  # rows decoded at a time by count()


@dataclass(frozen=True)
class StoreInfo:
    """What the enumerator knows of a store: variants of one store (fuel
    states) share a ``family``; ``kind`` is the interface kind it needs."""

    name: str
    family: str
    mass_kg: float
    kind: str


def config_id(loading: Mapping[str, str]) -> str:
    """Stable ID of a loading (station -> store; ``"empty"`` or absent
    stations carry nothing): the first 16 hex digits of the SHA-1 of the
    UTF-8 text ``"station=store;station=store"`` over the non-empty stations
    sorted by name.  The all-empty loading hashes the empty text.

    >>> config_id({"tip": "aim9", "inboard": "empty"}) == config_id({"tip": "aim9"})
    True
    >>> config_id({})
    'da39a3ee5e6b4b0d'
    """
    text = ";".join(f"{s}={loading[s]}" for s in sorted(loading) if loading[s] != EMPTY)
    return hashlib.sha1(text.encode("utf-8")).hexdigest()[:16]


# ----------------------------------------------------------------- names ---
def _hint(token: str, known) -> str:
    known = sorted(known)
    by_fold = {k.casefold(): k for k in known}
    close = difflib.get_close_matches(token.casefold(), list(by_fold), n=1, cutoff=0.6)
    if close:
        return f" (did you mean {by_fold[close[0]]!r}?)"
    if not known:
        return ""
    return " (known: " + ", ".join(known[:10]) + (", ..." if len(known) > 10 else "") + ")"


class _Names:
    """Resolves station and store names (exact, else unique case-insensitive
    match) and raises InputError with a suggestion otherwise."""

    def __init__(self, source: str, stations: list[str], catalogue: Mapping[str, StoreInfo]):
        self.source, self.stations, self.catalogue = source, stations, catalogue
        self.index = {s: i for i, s in enumerate(stations)}
        self.families: dict[str, list[str]] = {}
        for name, info in catalogue.items():
            self.families.setdefault(info.family, []).append(name)

    def fail(self, key: str | None, message: str):
        raise InputError(message, file=self.source, key=key)

    def _find(self, token, known, what: str, key: str) -> str:
        if not isinstance(token, str) or not token.strip():
            self.fail(key, f"expected a {what} name, got {token!r}")
        if token in known:
            return token
        folded = [k for k in known if k.casefold() == token.casefold()]
        if len(folded) == 1:
            return folded[0]
        self.fail(key, f"unknown {what} {token!r}{_hint(token, known)}")

    def station(self, token, key: str) -> int:
        return self.index[self._find(token, self.index, "station", key)]

    def store(self, token, key: str) -> str:
        """A concrete store name or EMPTY (for option lists and loadings)."""
        if isinstance(token, str) and token.casefold() == EMPTY:
            return EMPTY
        if isinstance(token, str) and token not in self.catalogue and token in self.families:
            variants = ", ".join(sorted(self.families[token]))
            self.fail(key, f"{token!r} is a store family, not a store; name one of its variants: {variants}")
        return self._find(token, list(self.catalogue) + [EMPTY], "store", key)

    def stores(self, token, key: str) -> tuple[str, frozenset]:
        """A store or family reference in a rule: (name, the stores it matches)."""
        name = self._find(token, set(self.catalogue) | set(self.families), "store or family", key)
        if name in self.catalogue and name in self.families and self.catalogue[name].family != name:
            self.fail(key, f"{name!r} is both a store and the family of {', '.join(sorted(self.families[name]))}; ambiguous")
        return name, frozenset(self.families.get(name, [])) | ({name} if name in self.catalogue else set())

    def fits(self, station: int, store: str, station_kinds: Mapping[str, str], key: str) -> None:
        if store == EMPTY:
            return
        st = self.stations[station]
        if st not in station_kinds:
            self.fail(key, f"station {st!r} has no interface kind, so {store!r} cannot be placed on it")
        need, have = self.catalogue[store].kind, station_kinds[st]
        if need != have:
            self.fail(key, f"store {store!r} needs interface kind {need!r} but station {st!r} is {have!r}")


# ----------------------------------------------------------------- rules ---
@dataclass(frozen=True)
class _Rule:
    kind: str  # never | requires | same | total-mass | max-stores | max-of | station-mass
    text: str
    key: str
    a_name: str = ""
    a: frozenset = frozenset()
    a_station: int | None = None
    b_name: str = ""
    b: frozenset = frozenset()
    b_station: int | None = None
    stations: tuple = ()
    limit: float = 0.0


def _side(toks: list[str]):
    """``X`` or ``X on S`` -> (X, S or None); None if neither."""
    if len(toks) == 1 and toks[0] != ",":
        return toks[0], None
    if len(toks) == 3 and toks[1].lower() == "on" and "," not in (toks[0], toks[2]):
        return toks[0], toks[2]
    return None


def _station_list(toks: list[str]):
    """``S1, S2 and S3`` (commas and/or 'and', Oxford comma allowed) -> names."""
    names, expect_name = [], True
    i = 0
    while i < len(toks):
        t = toks[i]
        if expect_name:
            if t == "," or t.lower() == "and":
                return None
            names.append(t)
        else:
            if t == "," and i + 1 < len(toks) and toks[i + 1].lower() == "and":
                i += 1
            elif t != "," and t.lower() != "and":
                return None
        expect_name = not expect_name
        i += 1
    return names if names and not expect_name else None


def _syntax(toks: list[str]):
    """The sentence's form and its raw words, or None if it has no known form."""
    low = [t.lower() for t in toks]
    if low[:1] == ["never"] and low.count("with") == 1:
        w = low.index("with")
        left, right = _side(toks[1:w]), _side(toks[w + 1 :])
        return ("never", left, right) if left and right else None
    if low.count("requires") == 1 and low.index("requires") == 1 and toks[0] != ",":
        right = _side(toks[2:])
        return ("requires", (toks[0], None), right) if right else None
    if len(low) > 4 and low[-4:] == ["carry", "the", "same", "store"]:
        names = _station_list(toks[:-4])
        return ("same", names) if names and len(names) >= 2 else None
    if len(low) == 7 and low[:5] == ["total", "store", "mass", "at", "most"] and low[6] == "kg":
        return ("total-mass", toks[5])
    if len(low) == 4 and low[:2] == ["at", "most"]:
        return ("max-stores", toks[2]) if low[3] in ("stores", "store") else ("max-of", toks[2], toks[3])
    if len(low) == 5 and low[1:3] == ["at", "most"] and low[4] == "kg":
        return ("station-mass", toks[0], toks[3])
    return None


def _parse_rule(sentence, key: str, names: _Names) -> _Rule:
    if not isinstance(sentence, str):
        names.fail(key, f"a rule must be a sentence (text), got {sentence!r}")
    text = " ".join(sentence.split())
    toks = re.sub(r"(\d)kg\b", r"\1 kg", text, flags=re.IGNORECASE).replace(",", " , ").split()
    form = _syntax(toks) if toks else None
    if form is None:
        names.fail(key, f"cannot read rule {text!r}; accepted forms: " + "; ".join(RULE_FORMS))

    def number(tok: str, whole: bool) -> float:
        what = "count" if whole else "limit"
        try:
            value = float(tok)
        except ValueError:
            names.fail(key, f"{what} {tok!r} in rule {text!r} is not a number")
        if not math.isfinite(value):
            names.fail(key, f"{what} {tok!r} in rule {text!r} is not a finite number")
        if value < 0:
            names.fail(key, f"{what} {tok!r} in rule {text!r} is negative")
        if whole and not re.fullmatch(r"\+?\d+", tok):
            names.fail(key, f"count {tok!r} in rule {text!r} is not a whole number")
        return int(tok) if whole else value

    kind = form[0]
    if kind in ("never", "requires"):
        (an, ast), (bn, bst) = form[1], form[2]
        a_name, a = names.stores(an, key)
        b_name, b = names.stores(bn, key)
        sa = None if ast is None else names.station(ast, key)
        sb = None if bst is None else names.station(bst, key)
        if kind == "never" and sa is not None and sa == sb:
            names.fail(key, f"rule {text!r} names station {names.stations[sa]!r} twice; a station carries one store")
        if kind == "requires" and a & b:
            both = ", ".join(sorted(a & b))
            names.fail(key, f"rule {text!r}: {a_name!r} and {b_name!r} overlap ({both}); ambiguous, name disjoint stores")
        return _Rule(kind, text, key, a_name, a, sa, b_name, b, sb)
    if kind == "same":
        idx = [names.station(t, key) for t in form[1]]
        for i in idx:
            if idx.count(i) > 1:
                names.fail(key, f"rule {text!r} names station {names.stations[i]!r} twice")
        return _Rule(kind, text, key, stations=tuple(idx))
    if kind == "total-mass":
        return _Rule(kind, text, key, limit=number(form[1], False))
    if kind == "max-stores":
        return _Rule(kind, text, key, limit=number(form[1], True))
    if kind == "max-of":
        limit = number(form[1], True)
        a_name, a = names.stores(form[2], key)
        return _Rule(kind, text, key, a_name, a, limit=limit)
    station = names.station(form[1], key)
    return _Rule(kind, text, key, stations=(station,), limit=number(form[2], False))


def _check_consistency(rules: list[_Rule], listed: list[set], names: _Names) -> None:
    """Contradictions among rules and option lists (see docs/enumeration.md)."""
    anywhere = set().union(*listed)
    for r in rules:
        if r.kind == "same":
            first = r.stations[0]
            for other in r.stations[1:]:
                for x, y in ((first, other), (other, first)):
                    missing = sorted(listed[x] - listed[y])
                    if missing:
                        sx, sy = names.stations[x], names.stations[y]
                        names.fail(r.key, f"rule {r.text!r}: {missing[0]!r} is an option of {sx!r} but not of {sy!r}")
        if r.kind != "requires" or not (r.a & anywhere):
            continue
        # the placements (station, store) that would satisfy the requirement
        need = {(s, b) for s, opts in enumerate(listed) for b in r.b & opts if r.b_station in (None, s)}
        if not need:
            where = "no station lists" if r.b_station is None else f"station {names.stations[r.b_station]!r} does not list"
            names.fail(r.key, f"rule {r.text!r} can never be met: {where} {r.b_name!r}, so {r.a_name!r} could never be carried")
        for n in rules:
            if n.kind != "never":
                continue
            for (na, sa, nb, sb) in ((n.a, n.a_station, n.b, n.b_station), (n.b, n.b_station, n.a, n.a_station)):
                dead = sorted(r.a & na & anywhere)
                if sa is None and dead and all(b in nb and sb in (None, s) for s, b in need):
                    names.fail(n.key, f"rule {n.text!r} contradicts {r.key} {r.text!r}: {dead[0]!r} could never be carried")


# ------------------------------------------------------------- the space ---
class LoadingSpace:
    """The admissible loadings of one configuration (make it with
    :func:`build_space`).

    ``choices[s]`` lists the option names of station ``s`` (``"empty"`` first
    if listed, then the listed stores in the user's order, then any stores or
    ``"empty"`` that only included loadings use).  A batch is an integer array
    of shape (b, S) of indices into ``choices``.

    Order: mixed-radix over the listed options of the stations that choose
    freely, last station fastest (a station tied by a same-store rule copies
    the first station of its group), then the extra included loadings in
    ``include`` order.  The order is the same in every run.
    """

    def __init__(self, stations, choices, n_listed, catalogue, rules, groups, excluded, include_rows):
        self.stations: tuple[str, ...] = tuple(stations)
        self.choices: tuple[tuple[str, ...], ...] = tuple(tuple(c) for c in choices)
        self._n_listed = list(n_listed)
        self._rules = [r for r in rules if r.kind != "same"]
        self._groups = groups  # list of station-index tuples, leader first
        S = len(self.stations)
        self._mass = [np.array([0.0 if c == EMPTY else float(catalogue[c].mass_kg) for c in ch]) for ch in self.choices]
        self._full = [np.array([c != EMPTY for c in ch]) for ch in self.choices]
        ids = {c: i for i, c in enumerate(sorted({c for ch in self.choices for c in ch}))}
        self._gid = [np.array([ids[c] for c in ch]) for ch in self.choices]
        self._tables = [self._rule_tables(r) for r in self._rules]
        # enumeration over free stations; followers copy their leader's store
        followers = {}
        for g in groups:
            lead = g[0]
            for f in g[1:]:
                pos = {c: i for i, c in enumerate(self.choices[f])}
                followers[f] = (lead, np.array([pos[c] for c in self.choices[lead][: n_listed[lead]]]))
        self._followers = followers
        self._free = [s for s in range(S) if s not in followers]
        self._radix = [self._n_listed[s] for s in self._free]
        self._size = math.prod(self._radix)
        self._excluded = sorted({self._reduced_index(row) for row in excluded} - {None})
        # included loadings not already admitted are appended once each
        extra, seen = [], set()
        for row in include_rows:
            if row in seen:
                continue
            seen.add(row)
            arr = np.array([row], dtype=np.intp)
            if self._reduced_index(row) is None or not self._admit(arr)[0]:
                extra.append(row)
        self._extra = np.array(extra, dtype=np.intp).reshape(len(extra), S)
        self._count: int | None = None

    # -- construction helpers
    def _rule_tables(self, r: _Rule):
        def member(stores, station):
            out = []
            for s, ch in enumerate(self.choices):
                t = np.array([c in stores for c in ch]) if station in (None, s) else None
                out.append(t if t is not None and t.any() else None)
            return out

        if r.kind in ("never", "requires", "max-of"):
            ta, tb = member(r.a, r.a_station), member(r.b, r.b_station)
            both = [None if x is None or y is None else x & y for x, y in zip(ta, tb)]
            return ta, tb, both
        return None

    def _reduced_index(self, row: tuple) -> int | None:
        """Position of a loading (choice indices) in the enumeration, or None
        if the enumeration never reaches it (unlisted option, broken group)."""
        if any(row[s] >= n for s, n in enumerate(self._n_listed)):
            return None
        for f, (lead, m) in self._followers.items():
            if row[f] != m[row[lead]]:
                return None
        index = 0
        for s, r in zip(self._free, self._radix):
            index = index * r + int(row[s])
        return index

    # -- vectorised evaluation
    @staticmethod
    def _tally(rows: np.ndarray, tables) -> np.ndarray:
        n = np.zeros(len(rows), dtype=np.int64)
        for s, t in enumerate(tables):
            if t is not None:
                n += t[rows[:, s]]
        return n

    def _admit(self, rows: np.ndarray) -> np.ndarray:
        """Rows (choice indices) that keep every rule, same-store included."""
        ok = np.ones(len(rows), dtype=bool)
        for g in self._groups:
            for f in g[1:]:
                ok &= self._gid[g[0]][rows[:, g[0]]] == self._gid[f][rows[:, f]]
        for r, tabs in zip(self._rules, self._tables):
            if r.kind == "never":
                na, nb, nab = (self._tally(rows, t) for t in tabs)
                ok &= na * nb - nab == 0
            elif r.kind == "requires":
                ok &= (self._tally(rows, tabs[0]) == 0) | (self._tally(rows, tabs[1]) > 0)
            elif r.kind == "max-of":
                ok &= self._tally(rows, tabs[0]) <= r.limit
            elif r.kind == "max-stores":
                ok &= self.counts(rows) <= r.limit
            elif r.kind == "total-mass":
                ok &= self.masses(rows) <= r.limit + MASS_TOL_KG
            else:  # station-mass
                s = r.stations[0]
                ok &= self._mass[s][rows[:, s]] <= r.limit + MASS_TOL_KG
        return ok

    def _decode(self, start: int, size: int) -> np.ndarray:
        """Rows start .. start+size-1 of the enumeration (start may exceed int64)."""
        digits, rem = [], start
        for r in reversed(self._radix):
            rem, d = divmod(rem, r)
            digits.append(d)
        digits.reverse()
        rows = np.empty((size, len(self.stations)), dtype=np.intp)
        carry, top = np.arange(size, dtype=np.int64), size - 1
        for pos in reversed(range(len(self._free))):
            col, d, r = self._free[pos], digits[pos], self._radix[pos]
            if top == 0:  # nothing carries any more: the column is constant
                rows[:, col] = d
                continue
            t = carry + d
            rows[:, col] = t % r
            carry, top = t // r, (top + d) // r
        for f, (lead, m) in self._followers.items():
            rows[:, f] = m[rows[:, lead]]
        return rows

    def _chunks(self, size: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(rows, keep) for consecutive chunks of the enumeration."""
        for start in range(0, self._size, size):
            rows = self._decode(start, min(size, self._size - start))
            keep = self._admit(rows)
            lo = bisect.bisect_left(self._excluded, start)
            hi = bisect.bisect_left(self._excluded, start + len(rows))
            if hi > lo:
                keep[np.array(self._excluded[lo:hi], dtype=np.int64) - start] = False
            yield rows, keep

    def _admits_something(self) -> bool:
        return len(self._extra) > 0 or any(keep.any() for _, keep in self._chunks(_CHUNK))

    # -- public API
    @property
    def raw_count(self) -> int:
        """Product of the numbers of listed options (exact int): every
        combination the option lists allow before rules."""
        return math.prod(self._n_listed)

    def count(self) -> int:
        """Exact number of admissible loadings (computed once, by streaming)."""
        if self._count is None:
            self._count = sum(int(keep.sum()) for _, keep in self._chunks(_CHUNK)) + len(self._extra)
        return self._count

    def iter_batches(self, batch_size: int = 65536) -> Iterator[np.ndarray]:
        """Yield every admissible loading once, as int arrays of shape
        (batch_size, S) (the last one may be shorter), in the fixed order."""
        if not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
        pending, held = [], 0
        sources = (rows[keep] for rows, keep in self._chunks(batch_size))
        for part in itertools.chain(sources, [self._extra]):
            if len(part):
                pending.append(part)
                held += len(part)
            while held >= batch_size:
                block = np.concatenate(pending) if len(pending) > 1 else pending[0]
                yield block[:batch_size]
                pending, held = ([block[batch_size:]] if held > batch_size else []), held - batch_size
        if held:
            yield np.concatenate(pending)

    def _rows(self, batch) -> np.ndarray:
        rows = np.asarray(batch)
        if rows.ndim != 2 or rows.shape[1] != len(self.stations) or not np.issubdtype(rows.dtype, np.integer):
            raise ValueError(f"expected an integer array of shape (b, {len(self.stations)}), got {rows.dtype} {rows.shape}")
        return rows

    def names(self, batch) -> list[dict[str, str]]:
        """The loadings of a batch as dicts over all stations (``"empty"`` included)."""
        rows = self._rows(batch)
        return [{st: self.choices[s][i] for s, (st, i) in enumerate(zip(self.stations, row))} for row in rows.tolist()]

    def masses(self, batch) -> np.ndarray:
        """Total store mass of each loading, kg."""
        rows = self._rows(batch)
        total = np.zeros(len(rows))
        for s, m in enumerate(self._mass):
            total += m[rows[:, s]]
        return total

    def counts(self, batch) -> np.ndarray:
        """Number of non-empty stations of each loading."""
        return self._tally(self._rows(batch), self._full)

    def config_ids(self, batch) -> list[str]:
        """Stable IDs of the loadings of a batch (see :func:`config_id`)."""
        rows = self._rows(batch)
        order = sorted(range(len(self.stations)), key=lambda s: self.stations[s])
        text = [[None if c == EMPTY else f"{self.stations[s]}={c}" for c in self.choices[s]] for s in range(len(self.stations))]
        out = []
        for row in rows.tolist():
            parts = [text[s][row[s]] for s in order]
            line = ";".join(p for p in parts if p is not None)
            out.append(hashlib.sha1(line.encode("utf-8")).hexdigest()[:16])
        return out

    def __repr__(self) -> str:
        return f"LoadingSpace({len(self.stations)} stations, raw_count={self.raw_count}, {len(self._rules) + len(self._groups)} rules)"


# ----------------------------------------------------------------- build ---
def _loading(entry, key: str, names: _Names, station_kinds) -> tuple[str, ...]:
    """A user's loading (station -> store) as a full tuple of store names."""
    if not isinstance(entry, Mapping):
        names.fail(key, f"a loading must be a table of station = store, got {entry!r}")
    out = [EMPTY] * len(names.stations)
    seen = set()
    for st, store in entry.items():
        s = names.station(st, key)
        if s in seen:
            names.fail(key, f"station {names.stations[s]!r} is named twice")
        seen.add(s)
        skey = f"{key}.{names.stations[s]}"
        out[s] = names.store(store, skey)
        names.fits(s, out[s], station_kinds, skey)
    return tuple(out)


def build_space(
    stations: Sequence[str],
    options: Mapping[str, Sequence[str]],
    catalogue: Mapping[str, StoreInfo],
    station_kinds: Mapping[str, str],
    rules: Sequence[str] = (),
    include: Sequence[Mapping[str, str]] = (),
    exclude: Sequence[Mapping[str, str]] = (),
    source: str = "<config>",
) -> LoadingSpace:
    """Check a loading table and its rules and set up the loading space.

    ``stations`` orders the stations; ``options[station]`` lists its options
    (store names or ``"empty"``; a station not in ``options`` is always
    empty); ``catalogue`` maps store names to :class:`StoreInfo`;
    ``station_kinds`` gives each station's interface kind; ``rules`` are
    sentences of :data:`RULE_FORMS`; ``include``/``exclude`` are loadings
    (station -> store, unnamed stations empty).  ``source`` names the config
    file in error messages.  Raises InputError for any fault, including
    contradictory rules and a space that admits nothing.

    >>> cat = {"aim9": StoreInfo("aim9", "aim9", 125.0, "rail")}
    >>> space = build_space(["left", "right"], {"left": ["empty", "aim9"], "right": ["empty", "aim9"]},
    ...                     cat, {"left": "rail", "right": "rail"}, ["left and right carry the same store"])
    >>> space.raw_count, space.count()
    (4, 2)
    """
    src = str(source)
    if isinstance(stations, str) or not isinstance(stations, Sequence) or not stations:
        raise InputError(f"expected a non-empty list of station names, got {stations!r}", file=src, key="stations")
    for i, st in enumerate(stations):
        if not isinstance(st, str) or not st or re.search(r"[\s,]", st):
            raise InputError(f"station name {st!r} must be a word without spaces or commas", file=src, key=f"stations[{i}]")
        if st.casefold() in {s.casefold() for s in stations[:i]}:
            raise InputError(f"station {st!r} is listed twice", file=src, key=f"stations[{i}]")
    if not isinstance(catalogue, Mapping):
        raise InputError(f"the store catalogue must be a table, got {catalogue!r}", file=src, key="catalogue")
    for name, info in catalogue.items():
        key = f"catalogue.{name}"
        if not isinstance(info, StoreInfo) or info.name != name:
            raise InputError(f"entry {name!r} is not a StoreInfo named {name!r}: {info!r}", file=src, key=key)
        if not all(isinstance(v, str) and v for v in (info.family, info.kind)):
            raise InputError(f"store {name!r} needs a family and an interface kind (text), got {info!r}", file=src, key=key)
        if name.casefold() == EMPTY:
            raise InputError(f"{EMPTY!r} is reserved for an empty station and cannot be a store name", file=src, key=key)
        m = info.mass_kg
        if isinstance(m, bool) or not isinstance(m, (int, float, np.number)) or not math.isfinite(m) or m < 0:
            raise InputError(f"store {name!r} has mass {m!r}; expected a finite number >= 0 kg", file=src, key=key)
    if not isinstance(station_kinds, Mapping):
        raise InputError(f"the station interface kinds must be a table, got {station_kinds!r}", file=src, key="stations")
    names = _Names(src, list(stations), catalogue)

    # option lists
    if not isinstance(options, Mapping):
        names.fail("stations", f"the options must be a table station -> list of stores, got {options!r}")
    listed: list[list[str]] = [[EMPTY] for _ in stations]
    given = set()
    for st, opts in options.items():
        s = names.station(st, f"stations.{st}")
        key = f"stations.{stations[s]}"
        if s in given:
            names.fail(key, f"station {stations[s]!r} has two option lists")
        given.add(s)
        if isinstance(opts, str) or not isinstance(opts, Sequence):
            names.fail(key, f"expected a list of options, got {opts!r}")
        if not opts:
            names.fail(key, f"station {stations[s]!r} has no options; list at least {EMPTY!r}")
        resolved = []
        for j, o in enumerate(opts):
            okey = f"{key}[{j}]"
            name = names.store(o, okey)
            if name in resolved:
                names.fail(okey, f"option {name!r} is listed twice for station {stations[s]!r}")
            names.fits(s, name, station_kinds, okey)
            resolved.append(name)
        listed[s] = ([EMPTY] if EMPTY in resolved else []) + [o for o in resolved if o != EMPTY]

    # rules
    if rules is None:
        rules = ()
    if isinstance(rules, str) or not isinstance(rules, Sequence):
        names.fail("rules", f"expected a list of rule sentences, got {rules!r}")
    parsed = [_parse_rule(r, f"rules[{i}]", names) for i, r in enumerate(rules)]
    _check_consistency(parsed, [set(o) for o in listed], names)
    parent = list(range(len(stations)))  # same-store groups by union-find

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for r in parsed:
        if r.kind == "same":
            for s in r.stations[1:]:
                a, b = sorted((root(r.stations[0]), root(s)))
                parent[b] = a
    members: dict[int, list[int]] = {}
    for s in range(len(stations)):
        members.setdefault(root(s), []).append(s)
    groups = [tuple(g) for g in members.values() if len(g) > 1]

    # include / exclude
    loads = {}
    for what, entries in (("include", include), ("exclude", exclude)):
        entries = () if entries is None else entries
        if isinstance(entries, (str, Mapping)) or not isinstance(entries, Sequence):
            names.fail(what, f"expected a list of loadings, got {entries!r}")
        loads[what] = [_loading(e, f"{what}[{i}]", names, station_kinds) for i, e in enumerate(entries)]
    excluded_at = {t: i for i, t in enumerate(loads["exclude"])}
    for i, t in enumerate(loads["include"]):
        if t in excluded_at:
            names.fail(f"include[{i}]", f"loading {_loading_text(stations, t)!r} is also listed as exclude[{excluded_at[t]}]")
    choices = [list(o) for o in listed]
    for t in loads["include"]:
        for s, c in enumerate(t):
            if c not in choices[s]:
                choices[s].append(c)
    index = [{c: i for i, c in enumerate(ch)} for ch in choices]
    include_rows = [tuple(index[s][c] for s, c in enumerate(t)) for t in loads["include"]]
    excluded = [tuple(index[s].get(c, len(choices[s])) for s, c in enumerate(t)) for t in loads["exclude"]]

    space = LoadingSpace(stations, choices, [len(o) for o in listed], catalogue, parsed, groups, excluded, include_rows)
    if not space._admits_something():
        names.fail("rules", f"the loading space admits nothing: every one of the {space.raw_count} raw combinations breaks a rule or is excluded")
    return space


def _loading_text(stations: Sequence[str], loading: Sequence[str]) -> str:
    """Readable text of a loading tuple, e.g. ``tip=aim9 inboard=mk84`` (``all empty``)."""
    text = " ".join(f"{s}={c}" for s, c in zip(stations, loading) if c != EMPTY)
    return text or "all empty"
