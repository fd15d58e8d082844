"""The worked example of docs/junction.md: theory numbers of one junction (Ic = 1 uA, C = 1 pF,
R = 100 Ohm, T = 50 mK) with a tunnel-junction noise source (Poisson, charge e) of I_N = 0.1 and
1 uA: the WKB rates for +-I_N at three biases each and the Fulton-Dunkleberger histograms of a
1e-4 A/s ramp. Writes one JSON object (the path given, default stdout).

    python scripts/junction_example.py docs/data/junction_example.json
"""

from __future__ import annotations

import json
import sys
import time

from escape._json import jsonable
from escape.junction import Junction
from escape.junction_theory import rate, switching_histogram

BASE = {"Ic": 1e-6, "C": 1e-12, "R": 100.0, "T": 0.05}
CASES = {1e-7: (0.88, 0.90, 0.92), 1e-6: (0.70, 0.73, 0.76)}
RAMP = 1e-4


def main(path=None):
    out = {"junction": BASE, "ramp_A_per_s": RAMP, "cases": []}
    for i_n, biases in CASES.items():
        case = {"noise_current": i_n, "points": []}
        for s in biases:
            j = Junction(**BASE, bias=s, noise_current=i_n)
            t = time.time()
            rp, rm = rate(j, sign=1), rate(j, sign=-1)
            p = j.problem()
            case["points"].append({"bias": s, "delta_U_over_kT": j.delta_U_over_kT,
                                   "delta_U_over_kT_eff": 2 * p.alpha * p.delta_U / p.theta,
                                   "rate_plus": rp["rate"], "rate_minus": rm["rate"],
                                   "S_over_gauss_plus": rp["S_over_gauss"],
                                   "S_over_gauss_minus": rm["S_over_gauss"],
                                   "asymmetry": rm["rate"] / rp["rate"] - 1, "wall_s": time.time() - t})
            print(case["points"][-1], file=sys.stderr, flush=True)
        j = Junction(**BASE, bias=biases[1], noise_current=i_n)
        t = time.time()
        case["histogram"] = switching_histogram(j, RAMP)
        case["histogram"]["wall_s"] = time.time() - t
        print(case["histogram"], file=sys.stderr, flush=True)
        out["cases"].append(case)
    g = Junction(**BASE, bias=0.95)
    out["thermal"] = {"describe": g.describe(), "rate": rate(g)["rate"],
                      "histogram": switching_histogram(g, RAMP)}
    text = json.dumps(jsonable(out, nonfinite_as_null=True), indent=1)
    if path:
        with open(path, "w") as f:
            f.write(text + "\n")
    else:
        print(text)


if __name__ == "__main__":
    main(*sys.argv[1:2])
