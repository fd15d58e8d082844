"""The noise options a user gives (the CLI's flags, a spec's fields), raw or grouped, read into a
law of the registry (:data:`escape.laws.LAWS`), with the one wording of their messages."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

from ._base import Groups, Law

__all__ = ["RAW_FIELDS", "GROUP_FIELDS", "LAW_FIELDS", "law_options", "law_field", "check_law_options",
           "law_class", "noise_from_options"]

#: The raw noise options common to every law: ``D``, pulse amplitude ``lam``, pulse rate.
RAW_FIELDS = ("D", "lam", "rate")
#: The grouped noise options (every law): ``theta``, ``ratio``, ``current``.
GROUP_FIELDS = ("theta", "ratio", "current")
#: The law options: its name ``noise``, the shapes ``back_ratio`` (bipoisson) and
#: ``transmission`` (binomial), the raw backward rate ``rate_back`` (bipoisson).
LAW_FIELDS = ("noise", "back_ratio", "transmission", "rate_back")


def _registry() -> dict:
    from . import LAWS

    return LAWS


def law_options(laws: Mapping) -> dict:
    """Every option that only one law of ``laws`` takes (its shape option, and a raw field that
    gives the shape) and that law."""
    out = {c.shape_option: c.name for c in laws.values() if c.shape_option}
    out.update({c.raw_shape_field: c.name for c in laws.values() if c.raw_shape_field})
    return out


def law_field(name: str) -> str:
    """A noise option as a field of :class:`~escape.problem.Problem` and of the scan plans, whose
    law is ``law`` (the specs' and the CLI's ``noise``): a ``label`` for the functions here."""
    return "law" if name == "noise" else name


def check_law_options(law: str, given: Iterable[str], *, label: Callable[[str], str] = str) -> None:
    """``ValueError`` if an option of ``given`` (the names the user set) belongs to a law other
    than ``law``: "X belongs to noise L (got noise M)", the names written by ``label`` (the one
    wording of the CLI, the specs, :class:`~escape.problem.Problem` and the scan plans)."""
    owners = law_options(_registry())
    for opt in given:
        owner = owners.get(opt)
        if owner is not None and owner != law:
            raise ValueError(f"{label(opt)} belongs to {label('noise')} {owner} "
                             f"(got {label('noise')} {law})")


def law_class(name: str, *, label: Callable[[str], str] = str) -> type:
    """The law class of a name (``ValueError`` naming the ``noise`` option otherwise)."""
    laws = _registry()
    try:
        return laws[name]
    except (KeyError, TypeError):
        raise ValueError(f"{label('noise')} must be one of {', '.join(laws)}, got {name!r}") from None


def noise_from_options(options: Mapping, *, alpha: float,
                       label: Callable[[str], str] = str) -> Law:
    """The noise a user gave, either raw (``D``, ``lam``, ``rate``) or grouped (``theta``,
    ``ratio``, ``current``), with its law.

    Parameters
    ----------
    options : mapping
        The user's options by field name (:data:`RAW_FIELDS`, :data:`GROUP_FIELDS`, ``noise``
        (a name of :data:`escape.laws.LAWS`, default ``"poisson"``), the shape options
        ``back_ratio`` (bipoisson) and ``transmission`` (binomial), and the raw ``rate_back``
        (bipoisson)); other keys are ignored, a value ``None`` counts as not given. Raw fields not
        given are 0.
    alpha : float
        Damping (needed to turn ``theta`` into ``D``).
    label : callable
        How a field is written to the user in messages (the CLI: ``lambda k: "--" + k``).

    Returns
    -------
    Law
        ``Poisson``, ``BiPoisson``, ``Exponential`` or ``Binomial``.

    Raises
    ------
    ValueError
        Both forms or neither given, ``theta`` or ``ratio`` missing, a shape option without its
        law, or a value out of range; the message names the field.
    """
    name = options.get("noise")
    cls = law_class("poisson" if name is None else name, label=label)
    check_law_options(cls.name, [k for k in law_options(_registry()) if options.get(k) is not None],
                      label=label)
    raw = {k: options[k] for k in RAW_FIELDS if options.get(k) is not None}
    grp = {k: options[k] for k in GROUP_FIELDS if options.get(k) is not None}
    shape = options.get(cls.shape_option) if cls.shape_option else None
    alt = cls.raw_shape_field  # a raw field that gives the shape instead (bipoisson: rate_back)
    alt_given = alt is not None and options.get(alt) is not None
    forms = f"{'/'.join(map(label, RAW_FIELDS))} or {'/'.join(map(label, GROUP_FIELDS))}"
    if raw and grp:
        given = [label(k) for k in sorted(raw) + sorted(grp)]
        raise ValueError(f"give the noise either as {forms.replace(' or ', ' or as ')}, not both "
                         f"(got {given})")
    if not (raw or grp):
        raise ValueError(f"no noise given: use {forms}")
    if cls.shape_option and shape is None and not (raw and alt_given):
        other = f" (or {label(alt)} with the raw form)" if alt else ""
        raise ValueError(f"{label('noise')} {cls.name} needs {label(cls.shape_option)} in "
                         f"{cls.shape_range}{other}")
    if shape is not None:
        try:
            shape = cls.check_shape(shape)
        except ValueError as exc:  # the shape option in the caller's spelling
            raise ValueError(label(cls.shape_option) + str(exc)[len(cls.shape_option):]) from None
    if grp:
        if "theta" not in grp or "ratio" not in grp:
            raise ValueError(f"{label('theta')} and {label('ratio')} are both needed (and "
                             f"{label('current')} when ratio > 0)")
        return cls.from_groups(Groups(grp["theta"], grp["ratio"], grp.get("current")), alpha=alpha,
                               shape=shape)
    if alt_given:
        if shape is not None:
            raise ValueError(f"give {label(alt)} or {label(cls.shape_option)}, not both")
        raw[alt] = options[alt]
    elif cls.shape_option:
        raw.update(cls.raw_shape(shape, float(raw.get("rate", 0.0))))  # shape checked above
    return cls(**raw)
