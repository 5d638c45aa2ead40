"""The paper's Table 1 from Python: the gain learned by RADP from full-arm data against the LQR
gain of the slow subsystem, per payload (the shipped scenarios/paper_m*.toml).

    python python/examples/table1.py
"""

from pathlib import Path

import flexarm

ROOT = Path(__file__).resolve().parents[2]

print("| payload [kg] | RADP K | LQR K | rel. error | iterations | rank | condition |")
print("|---|---|---|---|---|---|---|")
for p in ("0", "0.1", "0.2"):
    r = flexarm.learn(ROOT / "scenarios" / f"paper_m{p}.toml")
    k, l = r["k_learned"], r["k_lqr"]
    print(f"| {p} | [{k[0]:.4f}, {k[1]:.4f}] | [{l[0]:.4f}, {l[1]:.4f}] | {r['gain_error']:.3e} | {r['iterations']} | {r['rank']} | {r['condition']:.1f} |")
