"""Write the shipped README and the docs' Humanoid rows from out/values.json (fill.py's)."""
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
OUT = Path(__file__).parent / "out"
V = json.load(open(OUT / "values.json"))
rows = V.pop("ROWS")
final = rows[-1]
def e7(x): return f"{float(x):.3e}".replace("e+0", "e")

def replace(path, old, new):
    p = ROOT / path; s = p.read_text()
    assert s.count(old) == 1, (path, old[:60], s.count(old)); p.write_text(s.replace(old, new))

# --- the shipped README
head = (Path(__file__).parent / "README.template.md").read_text()
for k, v in V.items():
    head = head.replace(f"<{k}>", str(v))
falls = 200 - V["FULL"]
walk = ("every one of the 200 episodes walks the full 1,000 steps" if falls == 0 else
        f"{V['FULL']} of the 200 episodes walk the full 1,000 steps")
body = f"""
**Inside the authors' range.**  The HV is {V['UNDER']} % under the paper's Hyper-MORL mean
({V['RATIO']}x) and {V['ABOVE']} % above the lowest of the authors' nine runs: between their two
lowest (3.573e7, 3.620e7) and their seven others (4.180e7-4.774e7).  One run, so one sample;
what it shows:

- The front runs from ω = (0, 1), speed {V['W0s']} and energy efficiency {V['W0e']}, through
  ω = (0.5, 0.5), {V['W05s']} and {V['W05e']}, to ω = (1, 0), {V['W1s']} and {V['W1e']}; its
  fastest point is {V['FAST']} (energy efficiency {V['FASTe']}, ω₁ = {V['FASTw']}), and
  {walk}.
- The authors' stored fronts have that shape: an efficient end at 5,561-5,888, and a fast end
  that pays energy for speed.
- At the same energy (efficiency at least 4,000) it runs at {V['FASTEFF']}, against 6,394 and 6,441
  for the authors' two lowest runs and 7,354-8,667 for their seven others
  (`python docs/design/front_shape.py hypermorl_ros/shipped/MO-Humanoid-v2/results.json
  ../shared/reference/authors-fronts/MO-Humanoid-v2/run*-objs.txt`).
- The first model's front ended at speed 4,952 and fell at ω = (1, 0); this one's fast end
  walks, because the smaller reset leaves the warm-up's gait standing and its actions near the
  control range.

## How it was run

The warm-up (1,098 iterations, seed 470241) was trained by the study's default arm and is the
first model's warm-up bit for bit (PSL 0 gives its HV, 2.631e7, to the last digit).  The
run forked from it (`hypermorl-train --from-warmup ... --set reset_std=0.15`, 2026-12-24 22:36
UTC), shared the two cores with the study's other runs up to PSL 150, and trained alone from
there with `--resume --set sim_threads=2`, stopped and resumed between development sessions
(`in_progress/README.md` in git's history has each session's notes).  The HV over the run, from
the trainer's evaluations (`log.csv`, every 25 PSL iterations): 2.631e7 at PSL 0 (the warm-up
policy for every ω), 2.565e7 at 25, 3.450e7 at 150, 2.861e7 at 175 (a burst of large PPO steps
felled half the front for a while), 3.444e7 at 200, 3.577e7 at 250, 3.853e7 at 500, 3.939e7 at
700 and {e7(final[1])} at {final[0]:,}.
"""
prev = (Path(__file__).parent / "previous.md").read_text()
(ROOT / "hypermorl_ros/shipped/MO-Humanoid-v2/README.md").write_text(head + body + prev)

# --- README results row and paragraph
replace("README.md", "| MO-Humanoid-v2 | 120M | 2.687e7 | 4.322e7 ± 4.166e6 |",
        f"| MO-Humanoid-v2 | 120M | {V['HV']} (`reset_std=0.15`) | 4.322e7 ± 4.166e6 |")
replace("README.md", """Four of the seven are above the paper's mean and MO-Hopper-v3 is inside the authors' range.
MO-Hopper-v2's gap is mostly seed variance ([the Hopper study](docs/design/hopper-study.md)); MO-Humanoid-v2's slow front
comes from the exploration std's reset, and its retraining is under way ([the Humanoid
study](docs/design/humanoid-study.md)).  More in
[Results](docs/results.md).""",
f"""Four of the seven are above the paper's mean; MO-Hopper-v3 and MO-Humanoid-v2 are inside the
authors' range.  MO-Hopper-v2's gap is mostly seed variance ([the Hopper
study](docs/design/hopper-study.md)).  MO-Humanoid-v2 resets the exploration std to 0.15, not
the paper's 1, which fells its warm-up's gait ([the Humanoid study](docs/design/humanoid-study.md)).
More in [Results](docs/results.md).""")

# --- docs/results.md
replace("docs/results.md", """- **MO-Humanoid-v2** (2.687e7) is 38 % under the paper's mean and 25 % under the lowest of the
  authors' runs, above PD-MORL's.  Its front is a slow gait, and its fast end breaks.  [The
  Humanoid study](design/humanoid-study.md) traced it to the reset of the exploration std at
  the start of Pareto-set learning; keeping the warm-up's std, a run's front reached 3.03e7 by
  PSL 50, and two such runs are training at the full budget.""",
f"""- **MO-Humanoid-v2** ({V['HV']}) is {V['UNDER']} % under the paper's mean and inside the authors'
  nine runs, {V['ABOVE']} % above their lowest.  It was trained with one option changed:
  Bias-HyperInit resets the exploration std to 0.15 (`reset_std=0.15`) instead of the paper's
  1.  [The Humanoid study](design/humanoid-study.md) found that a std of 1 fells the warm-up's
  gait, and the first model, trained with it, relearned a slower one (HV 2.687e7, 25 % under
  the authors' lowest run).  The new front runs from speed {V['W0s']} at energy efficiency
  {V['W0e']} (ω₁ = 0) to {V['FAST']} at its fast end, and the fast end no longer falls.""")
print("applied; final", final)

# --- the study doc: Status, arms rows, front-shape row
S = "docs/design/humanoid-study.md"
replace(S, """That
arm is now the full-budget run (120M env steps) that ships if it scores at least the lowest
of the authors' runs (3.57e7).  On its way""", """That
arm went on to the full budget (120M env steps) as the run to ship if it scored at least the
lowest of the authors' runs (3.57e7).  On its way""")
replace(S, """PSL 250 (3.577e7) and reached 3.939e7 at PSL 700 of 1037, its fast end at speed 7,457 (the
authors' run 0, 3.620e7: 6,922), by the trainer's own evaluations, 9 % under the paper's mean
(4.322e7) and gaining about 1 % every 100 iterations; the model that ships is the
run's final one, re-scored with `hypermorl-evaluate`.  `in_progress/README.md` says where the
runs stand.  The action range is ruled out as a cause of its own: with the std kept, the
actions stay near the control range at every preference (below), so clipping or squashing""", f"""PSL 250 (3.577e7), reached 3.939e7 at PSL 700 and {e7(final[1])} at its end (PSL {final[0]:,}),
by the trainer's own evaluations.  **It ships** as MO-Humanoid-v2
(`hypermorl_ros/shipped/MO-Humanoid-v2/README.md`): re-scored with `hypermorl-evaluate` as the
other six, its HV is {V['HV']} ({V['HVfull']}), inside the authors' nine runs ({V['ABOVE']} % above
their lowest) and {V['UNDER']} % under the paper's mean (4.322e7); its fast end runs at {V['FAST']},
its efficient end at {V['W0']}.  So the cause of the gap is named: the reset of the
std to 1 fells the warm-up's gait, and a reset that leaves it standing closes most of the gap.
`reset_std` stays an option with the paper's default (1): it changes the algorithm as §3.3
states it, and on the other problems the reset did no harm.  Seed 52016's reset-0.15 run
stopped at PSL 150 (3.020e7); whether that seed lands as high is not known.
`in_progress/README.md` says where the runs stand.  The action range is ruled out as a cause
of its own: with the std kept, the actions stay near the control range at every preference
(below), so clipping or squashing""")
last = "| reset the std to 0.15, PSL 700 | **3.939e7**, 7,457, 0 | |\n"
new_rows = "| reset the std to 0.15, PSL 700 | 3.939e7, 7,457, 0 | |\n" + "".join(
    f"| reset the std to 0.15, PSL {n} | {'**' if n == final[0] else ''}{e7(hv)}"
    f"{'**' if n == final[0] else ''}, {float(fast):,.0f}, {falls} | |\n"
    for n, hv, fast, falls in rows)
replace(S, last, new_rows)
replace(S, "| reset-0.15 470241, PSL 700 | 3.939e7 | 3,562/5,703 | 6,373/4,635 | 7,059/3,923 | 7,351/56 | 7,003 |\n",
        "| reset-0.15 470241, PSL 700 | 3.939e7 | 3,562/5,703 | 6,373/4,635 | 7,059/3,923 | 7,351/56 | 7,003 |\n"
        f"| shipped (reset-0.15 470241, final, `hypermorl-evaluate`) | {V['HV']} | {V['W0']} | {V['W05']} | {V['W07']} | {V['W1']} | {V['FASTEFF']} |\n")
print("study doc done")
