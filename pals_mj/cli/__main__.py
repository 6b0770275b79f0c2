"""``python -m pals_mj.cli``: the same as the ``pals`` command."""

from pals_mj.cli import main

raise SystemExit(main())
