"""``tui-irl window --snapshot``: a picture of a logged state."""

from __future__ import annotations

import argparse

from tui_irl.analysis.snapshot import snapshot
from tui_irl.base.textsafe import shown
from tui_irl.cli.common import load_log


def window_snapshot(args: argparse.Namespace) -> int:
    """``tui-irl window --snapshot FILE.png LOG``: a picture of a logged state."""
    log = load_log(args.log)
    width, height = snapshot(log, args.snapshot, frame=args.frame, cell_size=args.cell_size,
                             heat=args.heat, force=args.force)
    print(f"wrote {shown(args.snapshot)} ({width}x{height})")
    return 0
