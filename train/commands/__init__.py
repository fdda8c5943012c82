"""The commands of ``so3loco``, a module per group, each adding its own parsers
(``add_commands``); ``train/cli.py`` dispatches."""
