"""``python -m fasteqa.cli``: the ``fasteqa`` command."""

from fasteqa.cli import main

raise SystemExit(main())
