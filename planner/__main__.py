"""``python -m planner``: the command line (see :mod:`planner.cli`; :func:`planner.cli.exit_now` ends
the process without the interpreter's teardown once the command has returned)."""

from planner.cli import exit_now, main

exit_now(main())
