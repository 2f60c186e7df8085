"""``ompl-tactical sweep``: a benchmark sweep on Dask (a local cluster or a scheduler)."""

from __future__ import annotations

import sys

from ..errors import TacticalError
from ._common import say

__all__ = ["run"]

SWEEP_EXTRA = "pip install 'ompl_tactical[sweep]'"


def run(args) -> int:
    """Run the sweep of ``args.spec`` into ``args.out``; 0 when every task succeeded, 1 when some
    failed (recorded in sweep.json), 130 on Ctrl-C (what finished is kept and merged)."""
    from ..sweep import load_spec

    spec = load_spec(args.spec)
    if args.workers is not None and args.workers < 1:
        raise TacticalError(f"`--workers` must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise TacticalError("give --workers (a local cluster) or --scheduler (an existing one), not both")
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise TacticalError(f"sweeps need Dask: {SWEEP_EXTRA}") from None
    from ..sweep.runner import run_sweep

    result = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                       progress=sys.stderr.isatty(), say=say, verbose=args.verbose)
    ok = sum(r.get("status") == "ok" for r in result.records)
    say(f"sweep: {ok} of {len(result.records)} tasks ok ({sum(bool(r.get('skipped')) for r in result.records)} from "
        f"before), {len(result.failed)} failed, {result.seconds:.1f} s -> {args.out}/ "
        f"({', '.join(p.name for p in result.outputs.values())})")
    for r in result.failed[:5]:
        say(f"  failed: {r['task']}: {r.get('error')}")
    if result.interrupted:
        return 130
    return 1 if result.failed else 0
