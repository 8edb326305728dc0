"""``python -m service`` runs the command line."""

from .cli.main import app

app(prog_name="arcball-render")
