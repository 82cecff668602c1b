"""Sample a cosmic-ray session's mutants, and score the sampled ones.

Usage:
    python scripts/mutate_sample.py sample SESSION N [SEED]
        keep a seeded random sample of N pending mutants, mark the rest skipped (N <= 0:
        keep all); run after ``cosmic-ray init`` and ``cr-filter-operators``.
    python scripts/mutate_sample.py score SESSION
        killed / survived among the executed mutants, with a 95 % Wilson interval
        (``cr-rate`` counts the skipped ones as complete).

``make mutate`` runs both. A sample estimates the score in an hour or less instead of the
~14 h the full set takes (~15 s a mutant on an idle core: numba recompiles the mutated
kernel, then the tests run).
"""

import math
import random
import sys

from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import TestOutcome, WorkerOutcome, WorkResult


def sample(session: str, n: int, seed: int) -> None:
    """Mark all but n pending work items (seeded choice) as skipped."""
    with use_db(session, WorkDB.Mode.open) as db:
        pending = sorted(item.job_id for item in db.pending_work_items)
        keep = set(pending if n <= 0 else random.Random(seed).sample(pending, min(n, len(pending))))
        for job_id in pending:
            if job_id not in keep:
                db.set_result(
                    job_id, WorkResult(output="not sampled", worker_outcome=WorkerOutcome.SKIPPED)
                )
    print(f"mutants: {len(pending)} after the operator filter, {len(keep)} sampled (seed {seed})")


def score(session: str) -> None:
    """Print the mutation score of the executed (not skipped) mutants."""
    with use_db(session, WorkDB.Mode.open) as db:
        outcomes = [r.test_outcome for _, r in db.results if r.worker_outcome != "skipped"]
        pending = sum(1 for _ in db.pending_work_items)
    n = len(outcomes)
    killed = sum(o == TestOutcome.KILLED for o in outcomes)
    survived = sum(o == TestOutcome.SURVIVED for o in outcomes)
    if n == 0:
        print("no mutant executed")
        return
    p, z = killed / n, 1.96
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    print(
        f"executed {n} ({pending} pending): killed {killed}, survived {survived}, other "
        f"{n - killed - survived}; score {100 * p:.0f} % (95 %: {100 * (centre - half):.0f}-"
        f"{100 * (centre + half):.0f} %)"
    )


def main(argv: list[str]) -> int:
    """Dispatch ``sample`` / ``score``."""
    if argv[:1] == ["sample"]:
        sample(argv[1], int(argv[2]), int(argv[3]) if len(argv) > 3 else 0)
    elif argv[:1] == ["score"]:
        score(argv[1])
    else:
        print(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
