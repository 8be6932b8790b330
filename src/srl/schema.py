"""Config keys declared once: a dataclass field holds a key's default, its one line of help and the values it
allows, and everything else (validation, the keys reference, error messages) is read from there.

    T: int = key(2, "unrolled steps of the weak operator in the target (Table 3)", least=1)
    latent: str = key("trunk", "which representation the objective shapes", choices=LATENTS)
"""

from dataclasses import MISSING, field, fields, is_dataclass

from omegaconf import OmegaConf

from srl.errors import UserError


def key(default, help, *, choices=(), least=None, above=None, most=None):
    """A config key: ``choices`` lists every allowed value; ``least`` and ``most`` bound a number inclusively,
    ``above`` exclusively."""
    return field(default=default, metadata={"help": help, "choices": tuple(choices), "least": least, "above": above,
                                            "most": most})


def section(cls, help):
    """A nested section (``srl.*``) of its own dataclass."""
    return field(default_factory=cls, metadata={"help": help})


def _bounds(least, above, most):
    if above is not None:
        return "must be positive" if above == 0 and most is None else f"must lie in ({above:g}, {most:g}]"
    if least is not None and most is not None:
        return f"must lie in [{least:g}, {most:g}]"
    if least == 0:
        return "must be zero or more"
    if least is not None:
        return f"must be at least {least:g}"
    return f"must be at most {most:g}"


def _interval(least, above, most):
    low = f"[{least:g}" if least is not None else f"({above:g}" if above is not None else "(-inf"
    return f"{low}, {most:g}]" if most is not None else f"{low}, inf)"


def check_values(cfg, schema):
    """Refuse, in one sentence, the first value of ``cfg`` outside what its field in ``schema`` allows."""
    for name, spec in walk(schema):
        value = OmegaConf.select(cfg, name)
        meta = spec.metadata
        if value is None:
            continue
        if meta.get("choices") and value not in meta["choices"]:
            raise UserError(f"{name}={value} is not one of {', '.join(meta['choices'])}")
        least, above, most = meta.get("least"), meta.get("above"), meta.get("most")
        if ((least is not None and value < least) or (above is not None and value <= above)
                or (most is not None and value > most)):
            raise UserError(f"{name}={value} {_bounds(least, above, most)}")


def walk(schema, prefix=""):
    """Every key of ``schema``, nested sections flattened: ``(dotted name, field)``."""
    for spec in fields(schema):
        factory = spec.default_factory
        if factory is not MISSING and is_dataclass(factory):
            yield from walk(factory, f"{prefix}{spec.name}.")
        else:
            yield f"{prefix}{spec.name}", spec


def _shown(value):
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if value == "":
        return "''"
    return str(value)


def reference(schema, sections):
    """The keys reference as Markdown: a table per section, ``sections`` mapping a section name (or "" for the
    top level) to a heading and one sentence."""
    rows = {}
    for name, spec in walk(schema):
        head, _, rest = name.rpartition(".")
        allowed = ", ".join(f"`{c}`" for c in spec.metadata.get("choices", ()))
        bounds = [spec.metadata.get(k) for k in ("least", "above", "most")]
        if not allowed and any(b is not None for b in bounds):
            allowed = _interval(*bounds)
        default = spec.default if spec.default is not MISSING else None
        rows.setdefault(head, []).append(f"| `{name}` | `{_shown(default)}` | {allowed} | "
                                         f"{spec.metadata.get('help', '')} |")
    out = []
    for head, (title, blurb) in sections.items():
        if head not in rows:
            continue
        out += [f"## {title}", "", blurb, "", "| key | default | allowed | meaning |", "|---|---|---|---|",
                *rows.pop(head), ""]
    if rows:
        raise ValueError(f"sections without a heading in the reference: {sorted(rows)}")
    return "\n".join(out)
