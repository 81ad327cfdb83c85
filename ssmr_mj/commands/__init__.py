"""One module per ``ssmr`` sub-command, each with ``add_parser(subparsers)``.

``add_parser`` registers the sub-command and sets ``func`` (a callable taking the parsed
arguments and returning the exit code) as the parser's default.
"""

COMMANDS = (
    "ssmr_mj.commands.demo",
    "ssmr_mj.commands.controllers",
    "ssmr_mj.commands.run",
    "ssmr_mj.commands.scenarios",
    "ssmr_mj.commands.batch",
    "ssmr_mj.commands.paper",
    "ssmr_mj.commands.mjcf",
    "ssmr_mj.commands.inspect",
    "ssmr_mj.commands.recover",
    "ssmr_mj.commands.replay",
)
"""Module names of the sub-commands, in the order ``ssmr --help`` lists them."""
