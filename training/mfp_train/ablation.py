"""Running an ablation's variants: one training subprocess each, a few at a time.

Shared by ablate_eth_ucy.py and ablate_vehicles.py. A variant is (name, what it changes, extra
trainer arguments); the arguments may name ``{runs}`` and ``{split}``, and a variant that starts from
another's checkpoint (``--init``) runs after all the others.
"""

from __future__ import annotations

import subprocess
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, List, Optional, Sequence, Tuple

Variant = Tuple[str, str, List[str]]


def run_variants(variants: Sequence[Variant], command: Callable[[int], List[str]], log_path: Callable[[int], str],
                 jobs: int, only: Optional[Sequence[str]], **fmt: str) -> None:
    """Runs ``command(i) + variant i's arguments`` for each selected variant, output to ``log_path(i)``."""
    def run(i_v):
        i, (_, _, extra) = i_v
        cmd = command(i) + [a.format(**fmt) for a in extra]
        with open(log_path(i), "w") as log:
            subprocess.run(cmd, check=True, stdout=log, stderr=subprocess.STDOUT)

    todo = [(i, v) for i, v in enumerate(variants) if only is None or str(i) in only]
    for wave in ([t for t in todo if "--init" not in t[1][2]], [t for t in todo if "--init" in t[1][2]]):
        with ThreadPoolExecutor(jobs) as ex:
            list(ex.map(run, wave))
