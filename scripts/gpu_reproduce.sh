#!/usr/bin/env bash
# The full reproduction on a GPU machine: CUDA tests, throughput, the paper sweep
# (resumable), and the per-run summaries for analysis elsewhere.
#
#   bash scripts/gpu_reproduce.sh OUTDIR [SWEEP_TIMEOUT_S] [PHASES]
#
# PHASES (comma-separated, default all): tests, regs (register-cap A/B of the escape kernel),
# throughput, scaling, profile (Nsight Compute), sweep, export. A machine call is limited to
# ~10 minutes, so run the phases over several calls, e.g. "tests,regs", then
# "sweep,export", then "throughput,scaling".
# Writes OUTDIR/cuda_tests.log, regs_*.json/.log, throughput.json/.log, scaling.json/.log,
# profile.log, sweep_PART.log, summaries_PART.json. The archives themselves are
# paper_PART.h5 in $ESCAPE_ARCHIVE_DIR (default /root); rerunning the sweep phase resumes them.
# SWEEP_PARTS (space-separated group patterns, default "all") splits the sweep.
# Then, on any machine:
#   python scripts/analyze_summaries.py scripts/paper.toml OUTDIR/summaries_*.json \
#       --figures docs/figures/paper --json docs/paper_analysis.json
# Needs warp-lang importable (e.g. PYTHONPATH=/root/site from ../shared/tools/warp-wheel-parts).
set -u
out=${1:?usage: gpu_reproduce.sh OUTDIR [SWEEP_TIMEOUT_S] [PHASES]}
limit=${2:-540}
phases=",${3:-tests,throughput,scaling,sweep,export},"
adir=${ESCAPE_ARCHIVE_DIR:-/root}
cd "$(dirname "$0")/.."
source scripts/gpu_env.sh
if has tests; then
  python3 -m pytest -q -m cuda -p no:cacheprovider > "$out/cuda_tests.log" 2>&1; tail -3 "$out/cuda_tests.log"
fi
if has regs; then
  for r in 0 64 72; do
    ESCAPE_MAX_REGISTERS=$r python3 benchmarks/throughput.py --device cuda --reps 5 --skip-baselines \
      --precisions float32 --out "$out/regs_$r.json" > "$out/regs_$r.log" 2>&1
    echo "max registers $r:"; tail -3 "$out/regs_$r.log"
  done
fi
if has throughput; then
  python3 benchmarks/throughput.py --device cuda --reps 5 --out "$out/throughput.json" > "$out/throughput.log" 2>&1
  tail -9 "$out/throughput.log"
fi
if has scaling; then
  python3 benchmarks/throughput.py --device cuda --scaling --reps 4 --out "$out/scaling.json" > "$out/scaling.log" 2>&1
  tail -14 "$out/scaling.log"
fi
if has profile; then
  ncu --kernel-name regex:escape_kernel --launch-skip 1 --launch-count 1 --section SpeedOfLight \
      --section Occupancy --section LaunchStats --section InstructionStats --section ComputeWorkloadAnalysis \
      python3 benchmarks/profile_launch.py --scheme count --precision float32 > "$out/profile.log" 2>&1
  grep -E "Registers Per|Achieved Occupancy|Theoretical Occupancy|Executed Instructions  |Issue Slots Busy|SM Busy|Duration" "$out/profile.log"
fi
# The sweep in parts (--only: each part has the full sweep's seeds), each into its own archive
# and exported at once, so that a machine lost mid-call costs only the part it was running.
# PART is a group pattern list; the parts of scripts/paper.toml: "fig2,ratio-*" "poisson-*".
for part in ${SWEEP_PARTS:-all}; do
  tag=$(echo "$part" | tr -c 'a-zA-Z0-9\n' '_' | sed 's/_*$//')
  only=""; [ "$part" != all ] && only="--only $part"
  if has sweep; then
    resume=""; [ -f "$adir/paper_$tag.h5" ] && resume="--resume"
    ( time timeout "$limit" python3 -c "import sys; from escape.cli import main; sys.exit(main())" \
        sweep scripts/paper.toml --out "$adir/paper_$tag.h5" --device cuda --no-progress $only $resume ) \
        >> "$out/sweep_$tag.log" 2>&1
    tail -4 "$out/sweep_$tag.log"
  fi
  if has export && [ -f "$adir/paper_$tag.h5" ]; then
    python3 scripts/analyze_summaries.py --export "$adir/paper_$tag.h5" "$out/summaries_$tag.json"
  fi
done
