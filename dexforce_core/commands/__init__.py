"""Subcommands of the `dexforce` CLI, one module per area; each exposes `register(sub)`.

They import their libraries lazily, inside the command, so building the parser stays fast
(no torch import unless a learning command runs)."""
