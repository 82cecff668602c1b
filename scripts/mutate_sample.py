"""Keep a seeded random sample of a cosmic-ray session's pending mutants; skip the rest.

Usage: python scripts/mutate_sample.py SESSION N [SEED]. N <= 0 keeps them all. Run it
after ``cosmic-ray init`` and ``cr-filter-operators`` (``make mutate`` does), so a mutation
score can be estimated in an hour or less instead of the ~14 h the full set takes (~15 s a
mutant on an idle core: numba recompiles the mutated kernel, then the tests run).
"""

import random
import sys

from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import WorkerOutcome, WorkResult


def main(argv: list[str]) -> int:
    """Mark all but N pending work items as skipped; print how many are left."""
    session, n = argv[0], int(argv[1])
    seed = int(argv[2]) if len(argv) > 2 else 0
    with use_db(session, WorkDB.Mode.open) as db:
        pending = sorted(item.job_id for item in db.pending_work_items)
        keep = set(pending if n <= 0 else random.Random(seed).sample(pending, min(n, len(pending))))
        for job_id in pending:
            if job_id not in keep:
                db.set_result(
                    job_id, WorkResult(output="not sampled", worker_outcome=WorkerOutcome.SKIPPED)
                )
    print(f"mutants: {len(pending)} after the operator filter, {len(keep)} sampled (seed {seed})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
