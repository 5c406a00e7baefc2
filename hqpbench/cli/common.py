"""Helpers the commands share: overrides, formats, printing statistics, refusing options."""

from __future__ import annotations

from pathlib import Path

import click

from ..exceptions import CanConfigError


def print_stats(title: str, summary: dict, per_bus: dict | None = None) -> None:
    """A statistics table; with several buses, the totals then each bus's own table."""
    click.echo(title)
    for key, value in summary.items():
        if isinstance(value, dict):
            value = ", ".join(f"{k} {v:.3f}" for k, v in value.items())
        click.echo(f"  {key:<20} {value}")
    for channel, own in (per_bus or {}).items():
        print_stats(f"{title}, bus {channel}", own)


def overrides(values: tuple[str, ...]):
    from ..experiment.overrides import parse_override

    return [parse_override(v) for v in values]


SET_HELP = "Override a key of the experiment, e.g. --set dt=0.005 --set levels[1].tasks[0].gain=0.3."


def refuse_given(where: str, *names: str) -> None:
    """A usage error (exit 2) for options the user gave that ``where`` does not read."""
    ctx = click.get_current_context()
    given = [name for name in names if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE]
    if given:
        opts = {p.name: max(p.opts, key=len) for p in ctx.command.params}  # the long flag, e.g. --log for log_file
        flags = ", ".join(opts.get(name, "--" + name.replace("_", "-")) for name in given)
        raise CanConfigError(f"{flags}: not read by {where}; drop it")


def residual_text(info) -> str:
    if info is None:
        return ""
    return "  ".join(f"{name} {value:.3g}" for name, value in list(info.residuals.items())[-3:])


def finite_option(value, name: str):
    if value is not None and value != value:  # FloatRange lets nan through
        raise click.BadParameter(f"{value!r} is not a number > 0", param_hint=name)
    return value


def parse_formats(text: str) -> tuple[str, ...]:
    formats = tuple(f.strip().lower() for f in text.split(",") if f.strip())
    bad = [f for f in formats if f not in ("pdf", "png", "svg")]
    if bad or not formats:
        raise click.BadParameter(f"{text!r}: give a comma-separated list of pdf, png, svg", param_hint="--format")
    return formats


def sweep_extremes(folder: Path, names: list[str] | None = None) -> list[str]:
    """Per metric, the completed variants with its least and greatest value (a sweep has no
    objective: both ends, for the reader to pick), and how many have no value (nan in the
    table: a time_to never crossed, a margin that never applied)."""
    from ..study.tables import extremes, finished_rows, without_value

    rows = finished_rows(folder)
    lines = [f"  {name}: least {lo:.6g} ({lo_id}), greatest {hi:.6g} ({hi_id})"
             for name, lo, lo_id, hi, hi_id in extremes(rows, names)]
    if names is None:
        names = sorted({k for r in rows for k in (r.get("metrics") or {})})
    lines += [f"  {name}: no value (nan) in {empty} of {done} completed variants (a time_to never crossed, "
              "or nothing to reduce)" for name, empty, done in without_value(rows, names)]
    return lines


#: hqpbench's own backends (hqp.backends.BUILTIN_BACKENDS, checked by tests/test_cli.py), written out
#: so that the command imports no numpy before it sets the BLAS threads
BACKEND_CHOICES = ("compiled", "cvxpy", "daqp-h", "direct")


class BackendName(click.ParamType):
    """A --backend value: hqpbench's own backends and every plugin's, read from the entry points'
    names only (a plugin is imported, and checked, when the backend is built)."""

    name = "backend"

    @staticmethod
    def names() -> list[str]:
        from importlib import metadata

        plugins = sorted({ep.name for ep in metadata.entry_points(group="hqpbench.backends")} - set(BACKEND_CHOICES))
        return [*BACKEND_CHOICES, *plugins]

    def get_metavar(self, param, ctx=None) -> str:  # click 8.2 passes ctx, older ones do not
        return "[" + "|".join(self.names()) + "]"

    def shell_complete(self, ctx, param, incomplete):
        from click.shell_completion import CompletionItem

        return [CompletionItem(n) for n in self.names() if n.startswith(incomplete)]

    def convert(self, value, param, ctx):
        names = self.names()
        if value not in names:
            self.fail(f"{value!r} is not one of {', '.join(map(repr, names))} (plugins' backends included: "
                      "`hqpbench solvers` lists them)", param, ctx)
        return value


BACKEND = BackendName()
