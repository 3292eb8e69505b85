"""The ``floorline`` command (DESIGN §7).

Subcommands live in ``floorline.commands.*`` and are imported only when used, so ``floorline --help``
stays fast and a command that needs torch does not slow one that does not. Every ``InputError``
becomes one line on stderr and exit status 2.
"""

from __future__ import annotations

import importlib
import sys

import click

from floorline.errors import InputError

# name -> "module:attribute" of a click command or group
COMMANDS: dict[str, str] = {
    "demo": "floorline.commands.demo:demo",
    "world": "floorline.commands.world:world",
    "collect": "floorline.commands.dataset:collect",
    "label": "floorline.commands.dataset:label",
    "dataset": "floorline.commands.dataset:dataset",
    "train": "floorline.commands.segmentation:train",
    "evaluate": "floorline.commands.segmentation:evaluate",
    "export": "floorline.commands.segmentation:export",
    "segment": "floorline.commands.segmentation:segment",
    "plan": "floorline.commands.planning:plan",
    "navigate": "floorline.commands.navigation:navigate",
    "bench": "floorline.commands.bench:bench",
    "error-map": "floorline.commands.error_map:error_map",
    "import-bag": "floorline.commands.bag:import_bag",
    "export-bag": "floorline.commands.bag:export_bag",
    "adapt": "floorline.commands.adapt:adapt",
}


class LazyGroup(click.Group):
    """A group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        target = COMMANDS.get(cmd_name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        module = importlib.import_module(module_name)
        return getattr(module, attr)

    def invoke(self, ctx: click.Context) -> object:
        try:
            return super().invoke(ctx)
        except InputError as exc:
            _close_progress_bars()
            click.echo(f"floorline: error: {one_line(str(exc))}", err=True)
            ctx.exit(2)
        except click.UsageError as exc:
            # A bad option value: one line (click prints usage, a hint and the error on 3-4 lines).
            where = exc.ctx.command_path if exc.ctx is not None else "floorline"
            click.echo(f"floorline: error: {one_line(exc.format_message())} (see '{where} --help')", err=True)
            ctx.exit(2)
        except OSError as exc:
            # The writer boundary: a read-only file system, a full disk, a folder where a file was
            # meant. One line naming the path, not a traceback (issue 12).
            _close_progress_bars()
            where = f"{exc.filename}: " if exc.filename else ""
            why = exc.strerror or str(exc) or type(exc).__name__
            click.echo(f"floorline: error: {where}{one_line(why)}", err=True)
            ctx.exit(2)
        except (KeyboardInterrupt, click.Abort):
            _close_progress_bars()
            # SIGINT: the conventional 128 + 2, as shells and most tools report it (click says
            # "Aborted!" and exits 1). Writers leave complete or resumable output behind.
            click.echo("floorline: interrupted", err=True)
            ctx.exit(130)


def _close_progress_bars() -> None:
    """Close live tqdm bars, so an error starts on its own line instead of after a half-drawn bar."""
    tqdm_mod = sys.modules.get("tqdm")
    if tqdm_mod is None:
        return
    for bar in list(getattr(tqdm_mod.tqdm, "_instances", ())):
        try:
            bar.close()
        except Exception:  # a bar that cannot close must not hide the error itself
            pass


def one_line(text: str) -> str:
    """``text`` on one line: the first non-empty line of a multi-line library message, trimmed."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if len(lines) <= 1:
        return lines[0] if lines else text
    return " ".join(lines)[:400]


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="floorline")
def cli() -> None:
    """Camera-only navigation for low-cost indoor robots."""


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    cli.main(args=argv, prog_name="floorline")


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
