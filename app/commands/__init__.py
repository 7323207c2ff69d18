"""The command modules of `exemplar` (app/cli.py puts them in its command tree): each holds
plain functions whose typed parameters Typer turns into options."""
