#!/usr/bin/env bash
# The full reproduction on a GPU machine in one go: CUDA tests, throughput, the paper sweep
# (resumable), and the per-run summaries for analysis elsewhere.
#
#   bash scripts/gpu_reproduce.sh OUTDIR [SWEEP_TIMEOUT_S]
#
# Writes OUTDIR/cuda_tests.log, throughput.json/.log, scaling.json/.log, sweep.log,
# paper_summaries.json. The
# archive itself is paper.h5 in $ESCAPE_ARCHIVE_DIR (default /root); rerunning resumes it.
# Then, on any machine:
#   python scripts/analyze_summaries.py scripts/paper.toml OUTDIR/paper_summaries.json \
#       --figures docs/figures/paper --json docs/paper_analysis.json
# Needs warp-lang importable (e.g. PYTHONPATH=/root/site from ../shared/tools/warp-wheel-parts).
set -u
out=${1:?usage: gpu_reproduce.sh OUTDIR [SWEEP_TIMEOUT_S]}
limit=${2:-540}
adir=${ESCAPE_ARCHIVE_DIR:-/root}
cd "$(dirname "$0")/.."
mkdir -p "$out"
# escape.kernels is the folder kernels/ (package-dir mapping); without an install, link it.
python3 -c "import escape.kernels.rng" 2>/dev/null || ln -sfn ../kernels escape/kernels
export PYTHONPATH="${PYTHONPATH:-}:$PWD" PYTHONUNBUFFERED=1
nvidia-smi -L
python3 -m pytest -q -m cuda -p no:cacheprovider > "$out/cuda_tests.log" 2>&1; tail -2 "$out/cuda_tests.log"
python3 benchmarks/throughput.py --device cuda --reps 5 --out "$out/throughput.json" > "$out/throughput.log" 2>&1
tail -8 "$out/throughput.log"
python3 benchmarks/throughput.py --device cuda --scaling --reps 4 --out "$out/scaling.json" > "$out/scaling.log" 2>&1
tail -12 "$out/scaling.log"
resume=""; [ -f "$adir/paper.h5" ] && resume="--resume"
( time timeout "$limit" python3 -c "import sys; from escape.cli import main; sys.exit(main())" \
    sweep scripts/paper.toml --out "$adir/paper.h5" --device cuda --no-progress $resume ) > "$out/sweep.log" 2>&1
tail -4 "$out/sweep.log"
python3 scripts/analyze_summaries.py --export "$adir/paper.h5" "$out/paper_summaries.json"
