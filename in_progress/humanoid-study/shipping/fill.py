"""Fill the docs with the shipped reset-0.15 Humanoid model's numbers (run after ship.sh)."""
import json, re, subprocess, sys
from pathlib import Path
import numpy as np

ROOT = Path(__file__).resolve().parents[3]
OUT = Path(__file__).parent / "out"
DST = ROOT / "hypermorl_ros/shipped/MO-Humanoid-v2"
RUN = ROOT / "in_progress/humanoid-study/reset-0.15/seed=470241"
r = json.loads(Path(sys.argv[1]).read_text()) if len(sys.argv) > 1 else json.loads((DST / "results.json").read_text())
obj = np.array(r["objectives"]); prefs = np.array(r["preferences"]); lens = np.array(r["episode_lengths"])
hv = r["hv"]
def e7(x): return f"{x:.3e}".replace("e+0", "e")
def at(w1):
    i = int(np.argmin(np.abs(prefs[:, 0] - w1))); return obj[i], lens[i], prefs[i]
full = int((lens == 1000).sum())
fi = int(np.argmax(obj[:, 0])); fast = obj[fi]; fastw = prefs[fi]
eff = obj[obj[:, 1] >= 4000]; fast_eff = eff[:, 0].max()
ratio = hv / 4.322e7
V = dict(HV=e7(hv), HVfull=f"{hv:.5e}", NND=r["num_nondominated"], SP=f"{r['sparsity']:,.0f}",
         EU=f"{r['eu']:,.0f}", RATIO=f"{ratio:.3f}", UNDER=f"{(1-ratio)*100:.0f}",
         ABOVE=f"{(hv/3.573e7-1)*100:.0f}", FULL=full)
for name, w in (("W0", 0.0), ("W05", 0.5), ("W07", 0.7), ("W09", 0.9), ("W1", 1.0)):
    o, l, p = at(w); V[name] = f"{o[0]:,.0f}/{o[1]:,.0f}"; V[name + "s"] = f"{o[0]:,.0f}"; V[name + "e"] = f"{o[1]:,.0f}"; V[name+"len"] = int(l)
V["FAST"] = f"{fast[0]:,.0f}"; V["FASTe"] = f"{fast[1]:,.0f}"; V["FASTw"] = f"{fastw[0]:.2f}"
V["FASTEFF"] = f"{fast_eff:,.0f}"
summary = (OUT / "summary.txt").read_text().splitlines()
S = {line[:20].strip(): line[20:].strip() for line in summary}
V["STEPS"] = S["env steps"].replace("(", "(").replace(" warm-up", " warm-up")
V["PEAK"] = S["peak HV"]; V["LAST"] = S["last HV"].split(" at ")[0]
V["WALL"] = S["trainer clock"]; V["SLOW"] = S["slowdowns taken out"]; V["THRU"] = S["median throughput"]
# the trainer's evaluations from PSL 725 on
rows = []
for path in sorted((RUN / "evaluations").glob("psl_*.json")):
    n = int(path.stem.split("_")[1])
    if n <= 700: continue
    d = json.loads(path.read_text()); o = np.array(d["objectives"]); L = np.array(d["episode_lengths"])
    rows.append((n, d["hv"], o[:, 0].max(), int((L < 1000).sum())))
V["ROWS"] = rows
print(json.dumps({k: v for k, v in V.items() if k != "ROWS"}, indent=1, default=str))
for row in rows: print(row)
json.dump(V, open(OUT / "values.json", "w"), default=str, indent=1)
