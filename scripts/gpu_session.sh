#!/usr/bin/env bash
# One GPU call of the 2026-12-23 work (issues 30-33): CUDA tests, the ramp kernel's throughput,
# the honest baselines, the inference end to end, the cost model's seconds and Ctrl-C on CUDA,
# the batch engine's sweep rate.
#
#   bash scripts/gpu_session.sh OUTDIR PHASES
#
# PHASES (comma-separated): tests, ramp, throughput, infer, cost, sweep-rate, sweep-rate-precision.
# Writes OUTDIR/<phase>.log and the JSON files named below; each phase's last lines go to stdout.
# Needs warp-lang importable (PYTHONPATH=$HOME/site from ../shared/tools/warp-wheel-parts).
set -u
out=${1:?usage: gpu_session.sh OUTDIR PHASES}
phases=",${2:?usage: gpu_session.sh OUTDIR PHASES},"
cd "$(dirname "$0")/.."
source scripts/gpu_env.sh
stamp() { echo "== $1 $(date -u +%H:%M:%S)"; }
if has tests; then
  stamp tests
  timeout 420 python3 -m pytest -q -m cuda -p no:cacheprovider > "$out/cuda_tests.log" 2>&1
  tail -4 "$out/cuda_tests.log"
fi
if has ramp; then
  stamp ramp
  timeout 300 python3 benchmarks/ramp_throughput.py --device cuda --reps 5 --experiment \
    --out "$out/ramp_throughput.json" > "$out/ramp.log" 2>&1
  tail -25 "$out/ramp.log"
fi
if has throughput; then
  stamp throughput
  timeout 400 python3 benchmarks/throughput.py --device cuda --reps 5 --precisions float32 \
    --out "$out/throughput.json" > "$out/throughput.log" 2>&1
  tail -9 "$out/throughput.log"
fi
if has infer; then
  stamp infer
  timeout 400 python3 scripts/infer_e2e.py --device cuda --events 200000 --dU-over-theta 4,5,6,7 \
    --out-dir /tmp/infer_e2e > "$out/infer_e2e_gpu.json" 2> "$out/infer.log"
  timeout 200 python3 scripts/infer_e2e.py --reuse --prefactor per-sign --dU-over-theta 4,5,6,7 \
    --out-dir /tmp/infer_e2e > "$out/infer_e2e_gpu_per_sign.json" 2>> "$out/infer.log"
  tail -5 "$out/infer.log"; head -c 1500 "$out/infer_e2e_gpu.json"; echo
fi
if has cost; then
  stamp cost
  {
    python3 -m escape simulate --theta 0.0006 --ratio 0.3 --current 0.015 --sign + --events 200000 \
      --device cuda --cost
    python3 -m escape simulate --theta 0.0006 --ratio 0.3 --current 0.015 --sign + --events 200000 \
      --device cuda --json
    rm -f /tmp/i.h5
    timeout -s INT 20 python3 -m escape simulate --theta 0.0006 --ratio 0.3 --current 0.015 --sign + \
      --events 100000000 --device cuda --out /tmp/i.h5
    echo "exit status $?"
    python3 -m escape info /tmp/i.h5
  } > "$out/cost.log" 2>&1
  tail -12 "$out/cost.log"
fi
if has sweep-rate; then
  stamp sweep-rate
  timeout 560 python3 benchmarks/sweep_rate.py scripts/paper.toml --device cuda \
    --point-rates fig2-p00,ratio-r1.000-m03,poisson-invI1-p00,poisson-invI5-p05,poisson-invI20-p01,poisson-invI120-m00 \
    --out "$out/sweep_rate_paper.json" > "$out/sweep_rate.log" 2>&1
  tail -6 "$out/sweep_rate.log"
fi
if has sweep-rate-precision; then
  stamp sweep-rate-precision
  timeout 560 python3 benchmarks/sweep_rate.py scripts/precision.toml --device cuda \
    --out "$out/sweep_rate_precision.json" > "$out/sweep_rate_precision.log" 2>&1
  tail -6 "$out/sweep_rate_precision.log"
fi
stamp done
