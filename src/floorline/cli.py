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
            click.echo(f"floorline: error: {exc}", err=True)
            ctx.exit(2)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="floorline")
def cli() -> None:
    """Camera-only navigation for low-cost indoor robots."""


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    cli.main(args=argv, prog_name="floorline")


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
