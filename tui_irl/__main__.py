"""``python -m tui_irl`` runs the same command as ``tui-irl``."""

from tui_irl.cli.main import main

raise SystemExit(main())
