"""Measured escape data for the inverse problem: one :class:`Point` per measured rate.

A point is what an experiment (or a simulation) knows: the sign of the noise current, the
nominal noise groups ``theta, ratio, current`` of :mod:`escape.laws` (the shape of the law is
*not* part of it: it is what is inferred), the damping and the potential (the bias), and the
counts: ``escapes`` seen in an observed ``total_time``. Read from a CSV file
(:func:`read_csv`, format in ``docs/inference.md``) or from an ``escape`` archive
(:func:`read_archive`: each complete run's problem and summary, the law's shape dropped).

The CSV reader takes the noise in one of the forms of :data:`NOISE_FORMS` (the grouped
``theta,ratio,current`` or the raw ``D,lam,rate``, as ``escape simulate`` takes them); a form in
physical units (``escape.junction``) is a new entry there that returns the same groups.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field

from ..laws import LAWS, Groups, noise_from_options
from ..potential import Cubic, Potential, Washboard
from ..problem import DEFAULT_ALPHA, parse_sign

__all__ = ["Point", "Setting", "read_csv", "read_archive", "write_csv", "check_points", "NOISE_FORMS",
           "COUNT_FORMS", "SI_COUNT_FORMS", "OPTIONAL_COLUMNS"]


@dataclass(frozen=True)
class Point:
    """One measured escape rate.

    Parameters
    ----------
    sign : int
        +1: noise pulses towards the barrier; -1: away from it.
    theta, ratio, current : float
        The nominal groups (``ratio = 0``: a Gaussian control, ``current`` then unused).
    escapes : int
        Escapes counted (>= 0).
    total_time : float
        Observed time (all particles together, model time units; > 0).
    law : str
        The shot-noise law of the all-cumulant model (a name of :data:`escape.laws.LAWS`).
    alpha : float
    potential : Potential
    log_Z, log_Z_err : float or None
        A prefactor ``log Z`` of ``T = Z exp(S/theta)`` from a simulation fit, and its error
        (the ``given`` prefactor of :mod:`escape.infer`).
    label : str
    """

    sign: int
    theta: float
    ratio: float
    current: float | None
    escapes: int
    total_time: float
    law: str = "poisson"
    alpha: float = DEFAULT_ALPHA
    potential: Potential = field(default_factory=Cubic)
    log_Z: float | None = None  # noqa: N815 - the package's symbol
    log_Z_err: float | None = None  # noqa: N815
    label: str = ""

    def setup_key(self) -> tuple:
        """What the WKB action depends on besides the sign and the law's shape."""
        cur = None if self.ratio == 0.0 else round(self.current, 14)
        return (tuple(sorted(self.potential.to_dict().items())), round(self.alpha, 14),
                round(self.ratio, 14), cur, self.law)


#: Noise column sets: name -> (columns, converter(row dict, alpha, law, line) -> Setting). The
#: converter gets the row's values as floats (missing: ``None``), its law and its line.
@dataclass(frozen=True)
class Setting:
    """What a noise form gives: the groups, and for a physical form the damping, the potential
    and the model time unit in seconds (``None``: the row's own ``alpha``/potential columns,
    times in model units)."""

    groups: Groups
    alpha: float | None = None
    potential: Potential | None = None
    time_unit: float | None = None


def _grouped(row, alpha, law, line):
    return Setting(Groups(row["theta"], row["ratio"], row.get("current")))


def _raw(row, alpha, law, line):
    opts = {k: row.get(k) for k in ("D", "lam", "rate", "rate_back", "back_ratio", "transmission")}
    return Setting(noise_from_options({"noise": law, **opts}, alpha=alpha).to_groups(alpha))


def _junction(row, alpha, law, line):
    """A junction (``escape.junction``) in SI units: ``Ic`` (A), ``C`` (F), ``T`` (K), ``bias``
    (``s``: the mean current through the junction over ``Ic``), ``R`` (Ohm) or ``Q``, and its
    noise source: ``noise_current`` (``I_N``, A), ``charge`` (pulse charge over ``e``, default
    1) and ``fano`` (``F2 = kappa_2/(charge e I_N)``: the law's own for poisson, 1, and
    exponential, 2; to be given for binomial and bipoisson, whose shape is what is inferred)."""
    from ..junction import Junction

    kw = {k: row[k] for k in ("Ic", "C", "T", "bias", "R", "Q") if row.get(k) is not None}
    if law in ("binomial", "bipoisson") and row.get("fano") is None:
        raise ValueError(f"noise {law}: give fano (F2 = kappa_2 / (charge e I_N), the source's measured "
                         "second cumulant): its shape is what is inferred")
    cls = LAWS[law]
    f2 = row["fano"] if row.get("fano") is not None else cls.unit_cumulant(2, 0.0) / cls.unit_cumulant(1, 0.0)
    if not f2 > 0:
        raise ValueError(f"fano must be > 0, got {f2!r}")
    # the law-independent part of the map (damping, D, the kick of one pulse, the potential):
    # a Poisson source of the same charge; then kappa_1 = I_N / Ic and kappa_2 = F2 lam kappa_1
    j = Junction(**kw, noise_current=row.get("noise_current") or 0.0, charge=row.get("charge") or 1.0)
    k1 = j.noise_current / j.Ic
    k2 = f2 * j.lam * k1
    theta = j.alpha * j.D + k2
    return Setting(Groups(theta, k2 / theta, k1 if k1 > 0 else None), j.alpha,
                   j.potential(row.get("potential_name", "washboard")), j.time_unit)


NOISE_FORMS = {"grouped": (("theta", "ratio"), _grouped), "raw": (("D", "lam", "rate"), _raw),
               "junction": (("Ic", "C", "T", "bias"), _junction)}
#: Count column sets: escapes with the observed time, its mean time per escape, or the rate; in
#: model time units, or (the junction form) in seconds.
COUNT_FORMS = {"total_time": lambda n, v: v, "mean_time": lambda n, v: n * v,
               "escape_rate": lambda n, v: n / v if v > 0 else math.nan}
SI_COUNT_FORMS = {"total_time_s": "total_time", "mean_time_s": "mean_time",
                  "escape_rate_per_s": "escape_rate"}
#: Columns a CSV may also have.
OPTIONAL_COLUMNS = ("id", "noise", "alpha", "potential", "a", "b", "tilt", "current", "rate_back",
                    "back_ratio", "transmission", "log_Z", "log_Z_err", "R", "Q", "noise_current", "charge",
                    "fano")


def _float(name, text, line):
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"line {line}: {name} = {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"line {line}: {name} = {text!r} is not finite")
    return v


def _potential(row, line):
    name = (row.get("potential") or "cubic").strip().lower()
    if name == "cubic":
        kw = {k: _float(k, row[k], line) for k in ("a", "b") if row.get(k) not in (None, "")}
        return Cubic(**kw)
    if name == "washboard":
        kw = {"tilt": _float("tilt", row["tilt"], line)} if row.get("tilt") not in (None, "") else {}
        return Washboard(**kw)
    raise ValueError(f"line {line}: potential must be cubic or washboard, got {name!r}")


#: The numeric columns, read as floats.
_NUMERIC = ("theta", "ratio", "current", "D", "lam", "rate", "rate_back", "back_ratio", "transmission",
            "Ic", "C", "T", "bias", "R", "Q", "noise_current", "charge", "fano")


def read_csv(path) -> list[Point]:
    """The points of a CSV file (one header line; ``#`` lines are comments).

    Required: ``sign``, a noise form (:data:`NOISE_FORMS`: ``theta,ratio[,current]``,
    ``D,lam,rate`` or a junction's ``Ic,C,T,bias`` with ``R`` or ``Q`` and its noise source),
    ``escapes`` and a count form (:data:`COUNT_FORMS`: ``total_time``, ``mean_time`` or
    ``escape_rate``; with a junction :data:`SI_COUNT_FORMS`, in seconds). ``ValueError`` with
    the line for anything else wrong.
    """
    try:
        with open(path, newline="") as fh:
            lines = [(i + 1, ln) for i, ln in enumerate(fh) if ln.strip() and not ln.lstrip().startswith("#")]
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text (CSV) file") from None
    if not lines:
        raise ValueError(f"{path}: no header line")
    reader = csv.DictReader([ln for _, ln in lines], skipinitialspace=True)
    cols = [c.strip() for c in (reader.fieldnames or [])]
    reader.fieldnames = cols
    known = {"sign", "escapes", *COUNT_FORMS, *SI_COUNT_FORMS, *OPTIONAL_COLUMNS,
             *(c for cs, _ in NOISE_FORMS.values() for c in cs)}
    unknown = [c for c in cols if c not in known]
    if unknown:
        raise ValueError(f"{path}: unknown column(s) {unknown}")
    for need in ("sign", "escapes"):
        if need not in cols:
            raise ValueError(f"{path}: missing column {need!r}")
    forms = [f for f, (cs, _) in NOISE_FORMS.items() if all(c in cols for c in cs)]
    if len(forms) != 1:
        opts = " or ".join(",".join(cs) for cs, _ in NOISE_FORMS.values())
        raise ValueError(f"{path}: missing noise columns: give {opts} (exactly one form)")
    form = forms[0]
    counts = [c for c in (*COUNT_FORMS, *SI_COUNT_FORMS) if c in cols]
    if len(counts) != 1:
        raise ValueError(f"{path}: missing column: give one of {', '.join(COUNT_FORMS)} with escapes "
                         f"(or, with junction columns, one of {', '.join(SI_COUNT_FORMS)})")
    ccol, conv = counts[0], NOISE_FORMS[form][1]
    if form == "junction":
        if ccol not in SI_COUNT_FORMS:
            raise ValueError(f"{path}: the junction columns take the times in seconds: give "
                             f"{', '.join(SI_COUNT_FORMS)} instead of {ccol}")
        clash = [c for c in ("alpha", "a", "b", "tilt") if c in cols]
        if clash:
            raise ValueError(f"{path}: column(s) {clash} with the junction columns: the junction sets the "
                             "damping and the potential (docs/junction.md)")
    elif ccol in SI_COUNT_FORMS:
        raise ValueError(f"{path}: {ccol} (seconds) needs the junction columns Ic, C, T, bias; in model "
                         f"units give {SI_COUNT_FORMS[ccol]}")
    points = []
    for (line, _), row in zip(lines[1:], reader, strict=False):
        row = {k: (v.strip() if isinstance(v, str) else v) for k, v in row.items()}
        if None in row or any(row.get(c) in (None, "") for c in ("sign", "escapes", ccol)):
            raise ValueError(f"line {line}: wrong number of fields or an empty required value")
        try:
            sign = parse_sign(row["sign"])
        except ValueError as exc:
            raise ValueError(f"line {line}: {exc}") from None
        n = _float("escapes", row["escapes"], line)
        if n < 0 or n != int(n):
            raise ValueError(f"line {line}: escapes must be an integer >= 0, got {row['escapes']}")
        v = _float(ccol, row[ccol], line)
        if v < 0 or (v == 0 and not ccol.startswith("escape_rate")):
            raise ValueError(f"line {line}: {ccol} must be > 0, got {row[ccol]}")
        t = COUNT_FORMS[SI_COUNT_FORMS.get(ccol, ccol)](int(n), v)
        if not (t > 0 and math.isfinite(t)):
            raise ValueError(f"line {line}: the observed time from {ccol} = {row[ccol]} with "
                             f"{int(n)} escapes is not > 0 (give a total time)")
        law = row.get("noise") or "poisson"
        if law not in LAWS:
            raise ValueError(f"line {line}: noise must be one of {', '.join(LAWS)}, got {law!r}")
        nums = {k: _float(k, row[k], line) for k in _NUMERIC if row.get(k) not in (None, "")}
        alpha = _float("alpha", row["alpha"], line) if row.get("alpha") not in (None, "") else DEFAULT_ALPHA
        try:
            if form == "junction":
                nums["potential_name"] = (row.get("potential") or "washboard").strip().lower()
            st = conv(nums, alpha, law, line)
            pot = st.potential if st.potential is not None else _potential(row, line)
        except ValueError as exc:
            raise ValueError(f"line {line}: {exc}") from None
        if st.alpha is not None:
            alpha = st.alpha
        if st.time_unit is not None:
            t = t / st.time_unit  # seconds -> model time
        groups = st.groups
        lz = {k: _float(k, row[k], line) for k in ("log_Z", "log_Z_err") if row.get(k) not in (None, "")}
        points.append(Point(sign, groups.theta, groups.ratio, groups.current, int(n), float(t), law, alpha,
                            pot, lz.get("log_Z"), lz.get("log_Z_err"), row.get("id") or f"line {line}"))
    check_points(points, str(path))
    return points


def read_archive(path) -> list[Point]:
    """The complete runs of an ``escape`` archive as points: each run's sign, groups, law,
    damping and potential and its summary's escapes and total time. The law's shape (the truth
    of a simulation) is left out."""
    from .. import archive

    try:
        ids = archive.list_runs(path)
    except (OSError, archive.ArchiveError) as exc:
        raise ValueError(f"{path}: cannot read the archive ({exc})") from None
    points = []
    for rid in ids:
        r = archive.read_run(path, rid)
        p = r.problem
        points.append(Point(p.sign, p.theta, p.ratio, p.current if p.ratio > 0 else None, int(r.events),
                            float(r.total_time), p.law, p.alpha, p.potential, label=rid))
    check_points(points, str(path))
    return points


def check_points(points, where: str = "data") -> None:
    """``ValueError`` for data no inference can use: no points, one sign only, mixed laws."""
    if not points:
        raise ValueError(f"{where}: no data points")
    signs = {p.sign for p in points if p.ratio > 0}
    if signs != {1, -1}:
        raise ValueError(f"{where}: points of one sign only ({'+' if 1 in signs else '-'}): the third "
                         "cumulant needs both signs of the noise current")
    laws = {p.law for p in points if p.ratio > 0}
    if len(laws) > 1:
        raise ValueError(f"{where}: points of several laws {sorted(laws)}: infer one law at a time")
    if sum(p.escapes for p in points) == 0:
        raise ValueError(f"{where}: no escapes in any point: the rates are not measured")


def write_csv(path, points) -> None:
    """Write points in the grouped CSV form (``docs/inference.md``)."""
    cols = ["id", "sign", "noise", "theta", "ratio", "current", "alpha", "potential", "a", "b", "tilt",
            "escapes", "total_time"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for p in points:
            pot = p.potential.to_dict()
            w.writerow([p.label, f"{p.sign:+d}", p.law, repr(p.theta), repr(p.ratio),
                        "" if p.current is None else repr(p.current), repr(p.alpha), pot["name"],
                        pot.get("a", ""), pot.get("b", ""), pot.get("tilt", ""), p.escapes,
                        repr(p.total_time)])
