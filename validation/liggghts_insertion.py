"""What LIGGGHTS 3.8 inserts, and when: the reference data of tests/test_feed.py and
tests/test_insertion.py.

    python validation/liggghts_insertion.py > tests/data/liggghts_insertion.json

Runs ``liggghts`` (on the PATH) on small decks and records:

- ``timing``: the steps at which ``fix insert/rate/region`` and ``fix insert/pack insert_every``
  insert their packets and how many particles each holds, for a fix given at step 0 and one
  given at step 300 (LIGGGHTS prints "inserted N particle templates ... at step S");
- ``first_packet``: the particles one ``insert/pack`` packet places (all_in yes, maxattempt 50
  by default, three seeds) in the insertion regions of the tutorials movingMeshGran (a box
  asked for 1500 spheres of 0.08 m, far more than fit) and heatTransfer_1 (a cylinder at
  volume fraction 0.25 of 0.008 m spheres);
- ``refills``: the packets of an ``insert/pack insert_every 100 particles_in_region 1500`` in
  movingMeshGran's box without gravity, so that each packet tops up the unmoved bed of the
  packets before it (eight seeds): the first packet places about 760, the later ones a few
  tens, as LIGGGHTS gives them more tries the fuller the region is (its calc_maxtry).
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

HEADER = """units si
atom_style granular
boundary f f f
newton off
communicate single vel yes
region box block {box} units box
create_box 1 box
neighbor {skin} bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 1e7
fix m2 all property/global poissonsRatio peratomtype 0.3
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.5
fix m4 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style gran model hertz tangential history
pair_coeff * *
timestep 1e-5
fix 1 all nve/sphere
fix pts all particletemplate/sphere 15485863 atom_type 1 density constant 2500 radius constant {radius}
fix pdd all particledistribution/discrete 15485867 1 pts 1.0
"""

TIMING = HEADER.format(box="0 0.1 0 0.1 0 0.1", skin=0.002, radius=0.002) + """
region ins block 0.01 0.09 0.01 0.09 0.01 0.09 units box
fix ins all {style} seed 49979687 distributiontemplate pdd {rate} insert_every 100 \
overlapcheck yes all_in yes {target} region ins
thermo 100
run 300
unfix ins
fix ins2 all {style} seed 86028121 distributiontemplate pdd {rate} insert_every 100 \
overlapcheck yes all_in yes {target2} region ins
run 300
"""
# (the general keywords come first, insert/pack's target after them)
# (the general keywords come first, insert/pack's target after them; the second insert/pack
# asks for more than the first left in the region)
TIMING_AMOUNTS = {"insert/rate/region": {"rate": "nparticles INF particlerate 10000",
                                         "target": "", "target2": ""},
                  "insert/pack": {"rate": "", "target": "particles_in_region 400",
                                  "target2": "particles_in_region 800"}}

FIRST_PACKET = {
    "movingMeshGran": HEADER.format(box="-1 1 -0.5 0.5 -0.5 0.5", skin=0.05, radius=0.04) + """
region bc block -0.9 0.9 -0.4 0.4 -0.5 -0.0 units box
fix ins all insert/pack seed {seed} distributiontemplate pdd insert_every once \
overlapcheck yes all_in yes particles_in_region 1500 region bc
run 1
""",
    "heatTransfer_1": HEADER.format(box="-0.05 0.05 -0.05 0.05 0 0.15", skin=0.002,
                                    radius=0.004) + """
region bc cylinder z 0. 0. 0.045 0.00 0.15 units box
fix ins all insert/pack seed {seed} distributiontemplate pdd insert_every once \
overlapcheck yes all_in yes volumefraction_region 0.25 region bc
run 1
"""}
SEEDS = (32452843, 49979687, 86028121)
REFILLS = HEADER.format(box="-1 1 -0.5 0.5 -0.5 0.5", skin=0.05, radius=0.04) + """
region bc block -0.9 0.9 -0.4 0.4 -0.5 -0.0 units box
fix ins all insert/pack seed {seed} distributiontemplate pdd insert_every 100 \
overlapcheck yes all_in yes particles_in_region 1500 region bc
run 700
"""
REFILL_SEEDS = (32452843, 49979687, 67867967, 86028121, 104395301, 122949829, 141650963,
                160481219)


def insertions(deck: str) -> list[dict]:
    with tempfile.TemporaryDirectory() as work:
        Path(work, "in.deck").write_text(deck)
        subprocess.run(["liggghts", "-in", "in.deck", "-log", "log.deck"], cwd=work,
                       stdout=subprocess.DEVNULL, check=True)
        log = Path(work, "log.deck").read_text()
    return [{"fix": fix, "count": int(count), "step": int(step)} for fix, count, step in
            re.findall(r"Particle insertion (\S+): inserted (\d+) particle templates "
                       r"\(mass \S+\) at step (\d+)", log)]


def main():
    with tempfile.TemporaryDirectory() as work:     # (liggghts -h writes log.liggghts)
        version = subprocess.run(["liggghts", "-h"], capture_output=True, text=True,
                                 cwd=work).stdout
    data = {"liggghts": next((line.strip() for line in version.splitlines()
                              if "LIGGGHTS" in line and "Version" in line), ""),
            "timing": {style: {"deck": TIMING.format(style=style, **amount),
                               "insertions": insertions(TIMING.format(style=style, **amount))}
                       for style, amount in TIMING_AMOUNTS.items()},
            "first_packet": {name: {"deck": deck, "seeds": list(SEEDS),
                                    "counts": [insertions(deck.format(seed=seed))[0]["count"]
                                               for seed in SEEDS]}
                             for name, deck in FIRST_PACKET.items()},
            "refills": {"deck": REFILLS, "seeds": list(REFILL_SEEDS),
                        "packets": [[row["count"] for row in insertions(REFILLS.format(seed=seed))]
                                    for seed in REFILL_SEEDS]}}
    json.dump(data, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
