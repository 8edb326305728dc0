"""``python -m service`` runs the command line."""

from .cli.main import app

if __name__ == "__main__":
    app(prog_name="arcball-render")
