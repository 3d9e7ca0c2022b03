"""``python -m coopws``: the ``coopws`` command line."""

from .cli.main import run

run()
