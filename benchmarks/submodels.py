"""What rolling friction and cohesion cost on the settled-bed case, measured side by side in
one process.

  python benchmarks/submodels.py                    # 20k spheres, 1 thread
  python benchmarks/submodels.py --size 100k --threads 2 --rounds 20
  python benchmarks/submodels.py --each              # also epsd2 alone and sjkr alone

Two simulations of the same data file (benchmarks/settled_bed, as benchmarks/run.py):
model hertz + tangential history, and the same with rolling_friction = "epsd2" and cohesion =
"sjkr" (benchmarks/settle.py, model rolling_cohesion). Both settle, then take turns at timed
segments of ``--steps`` steps, the order swapped every round; the extra cost is the median of
the paired ratios of the rounds (as benchmarks/overhead.py). The two beds settle differently
(cohesion and rolling resistance change the forces), so the end state of each is printed: the
number of contacts shows that both do comparable work. Tests never assert on time; this script
only reports. ``--each`` adds two more simulations, epsd2 alone and sjkr alone, to tell the
cost of each model (all four settle the same material, whose interaction has the parameters
of both).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from alternating import (add_segment_options, check_at_least_one, settle_in_turns,  # noqa: E402
                         timed_turns)
from run import data_file, reference_folder, work_folder  # noqa: E402
from settle import build  # noqa: E402

MODELS = ("hertz", "rolling_cohesion")
# --each: the models one at a time (ContactModel keywords on top of hertz + history)
EACH = {"epsd2_alone": {"rolling_friction": "epsd2"}, "sjkr_alone": {"cohesion": "sjkr"}}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_segment_options(parser, rounds=20, steps=200)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--each", action="store_true",
                        help="also time epsd2 alone and sjkr alone")
    args = parser.parse_args(argv)
    check_at_least_one(parser, args, ("threads", "settle", "rounds", "steps"))
    data = data_file(work_folder(reference_folder(args.reference)), args.size)
    sims = {model: build(data, args.threads, model) for model in MODELS}
    if args.each:
        import fragdem
        for name, keywords in EACH.items():
            sim = build(data, args.threads, "rolling_cohesion")
            sim.contact_model = fragdem.ContactModel(normal="hertz", **keywords)
            sims[name] = sim
    settle_in_turns(sims, args.settle)
    times = timed_turns(sims, args.rounds, args.steps)
    ratios = [extra / plain for plain, extra in zip(times["hertz"], times["rolling_cohesion"])]
    each = {name: float(np.median([own / plain for plain, own in zip(times["hertz"],
                                                                       times[name])])) - 1.0
            for name in EACH if name in times}
    result = {"size": args.size, "N": sims["hertz"].particles.count, "threads": args.threads,
              "steps_per_segment": args.steps, "rounds": args.rounds,
              "ms_per_step": {model: float(np.median(values)) for model, values in times.items()},
              "segments_ms_per_step": times, "ratios": ratios,
              "extra_cost_median": float(np.median(ratios)) - 1.0,
              "extra_cost_range": (min(ratios) - 1.0, max(ratios) - 1.0),
              "extra_cost_each": each,
              "contacts": {model: sim.contact_count() for model, sim in sims.items()},
              "max_z": {model: float(sim.particles.positions[:, 2].max())
                        for model, sim in sims.items()}}
    print(f"{args.size} ({result['N']} spheres), {args.threads} thread(s), {args.rounds} rounds "
          f"of {args.steps} steps:")
    for model in sims:
        print(f"  {model:17s} {result['ms_per_step'][model]:8.3f} ms/step (median), "
              f"{result['contacts'][model]} contacts, highest centre "
              f"{1e3 * result['max_z'][model]:.2f} mm at the end")
    print(f"  extra cost of epsd2 + sjkr: {100 * result['extra_cost_median']:+.1f} % (median of "
          f"the paired rounds; range {100 * result['extra_cost_range'][0]:+.1f} to "
          f"{100 * result['extra_cost_range'][1]:+.1f} %)")
    for name, cost in each.items():
        print(f"  extra cost of {name.replace('_', ' ')}: {100 * cost:+.1f} % (median)")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
