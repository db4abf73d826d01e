#!/usr/bin/env bash
# The paper's 1-D benchmark end to end: the pure-MD baseline, the coupled run with the absorber
# (configs/wave1d.toml), without it, and with the paper's frozen filter in the paper's layout;
# the macro error of each against the baseline; the paper's Figs. 7-9 over all four.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
pb=./target/release/peribridge
$pb baseline configs/wave1d.toml --force --quiet
for s in wave1d wave1d-nofilter wave1d-paperfilter; do
  $pb run configs/$s.toml --force --quiet
  $pb compare runs/$s-coupled runs/wave1d-baseline > /dev/null
done
$pb overlay --force --out runs/wave1d-figures runs/wave1d-baseline runs/wave1d-coupled runs/wave1d-nofilter-coupled runs/wave1d-paperfilter-coupled > /dev/null
python3 - <<'PY'
import json
rows = [("pure MD baseline", "runs/wave1d-baseline"), ("absorber (wave1d)", "runs/wave1d-coupled"),
        ("no filter", "runs/wave1d-nofilter-coupled"), ("paper's frozen filter", "runs/wave1d-paperfilter-coupled")]
print(f"{'run':<24}{'eps_res(30ps)':>14}{'eps_res(50ps)':>14}{'macro_err(5000)':>16}{'absorbed':>10}{'s/MD step':>11}")
for name, d in rows:
    m = json.load(open(d + "/summary.json"))["metrics"]
    r = m.get("residual_energy_at", {})
    me = m.get("macro_error", {}).get("5000")
    # The baseline is the reference of e_M: "—" there, and wherever a figure is undefined.
    num = lambda v, w, f: f"{v:>{w}{f}}" if v is not None else f"{'—':>{w}}"
    print(f"{name:<24}{num(r.get('30'), 14, '.3e')}{num(r.get('50'), 14, '.3e')}"
          f"{num(me, 16, '.3e')}{num(m.get('absorbed_energy', 0.0), 10, '.2e')}{num(m['seconds_per_md_step'], 11, '.2e')}")
print("(s/MD step: one run each, ±25 % on a shared machine; `peribridge bench coupling` measures the overhead)")
PY
echo "plots: runs/wave1d-figures/profiles_2250.png, profiles_5000.png, residual.png; each run's own energy.png and profiles.png in runs/<scene>-<mode>/"
