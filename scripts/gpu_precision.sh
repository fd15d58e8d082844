#!/usr/bin/env bash
# GPU runs of the precision, transition and laws issues (12, 13, 14): each phase writes under OUTDIR.
#
#   bash scripts/gpu_precision.sh OUTDIR PHASES [TIMEOUT_S]
#
# PHASES (comma-separated): precision (scripts/precision.toml; or its parts precision-ratio and
# precision-poisson, or precision-only with $PRECISION_ONLY and $PRECISION_TAG, each into its own
# archive), dt (scripts/precision_dt.toml), precision-rest and dt-rest (the points of those two
# that the run of 2026-12-21 did not reach),
# transition (scripts/transition_s_minus_gpu.toml), ab (benchmarks/ab_gpu.sh against $AB_BEFORE),
# laws-throughput (benchmarks/throughput.py --laws; laws-throughput-trees: the same in other
# trees), laws (scripts/laws_gpu.toml; its groups
# $LAWS_ONLY only, e.g. 'laws-*-r0.6', into laws_gpu_$LAWS_TAG.h5 when $LAWS_TAG is set), laws-core
# (scripts/laws_gpu_core.toml: its S/theta <= 11 points; laws-core-only: its groups $LAWS_ONLY into
# laws_gpu_core_$LAWS_TAG.h5), laws-rest (scripts/laws_gpu_rest.toml: the
# points the run of 2026-12-22 did not reach), laws-rest2 (scripts/laws_gpu_rest2.toml: what no
# committed run reached), laws-exponential-tail (scripts/laws_gpu_exponential_tail.toml),
# transient (benchmarks/transient_bias.py), point-rates and point-rates-before (benchmarks/point_rate.py
# on $RATE_POINTS of scripts/laws_gpu.toml, in this tree and in $RATES_BEFORE; point-rates-trees: in
# each tree of $RATES_TREES),
# tests (CUDA tests). Each sweep runs with a timeout into $ESCAPE_ARCHIVE_DIR/NAME.h5 (default
# /root; rerunning resumes it) and is exported at once to OUTDIR/summaries_NAME.json.
# Needs warp-lang importable (e.g. PYTHONPATH=$HOME/site from scripts/warp_wheel_xz.sh or
# ../shared/tools/warp-wheel-parts).
set -u
out=${1:?usage: gpu_precision.sh OUTDIR PHASES [TIMEOUT_S]}
phases=",${2:?usage: gpu_precision.sh OUTDIR PHASES [TIMEOUT_S]},"
limit=${3:-420}
adir=${ESCAPE_ARCHIVE_DIR:-/root}
cd "$(dirname "$0")/.."
source scripts/gpu_env.sh
sweep() {  # NAME [TAG ONLY]: scripts/NAME.toml -> $adir/TAG.h5 -> $out/summaries_TAG.json
  local name=$1 tag=${2:-$1} only="" resume=""
  [ -n "${3:-}" ] && only="--only $3"
  [ -f "$adir/$tag.h5" ] && resume="--resume"
  # --time-limit starts no point predicted to overrun (a point killed by timeout is lost and
  # rerun from its start); timeout stays as the backstop
  ( time timeout "$limit" python3 -c "import sys; from escape.cli import main; sys.exit(main())" \
      sweep "scripts/$name.toml" --out "$adir/$tag.h5" --device cuda --no-progress $only $resume \
      --time-limit $(( limit > 60 ? limit - 20 : limit * 2 / 3 )) ) \
      >> "$out/sweep_$tag.log" 2>&1
  tail -4 "$out/sweep_$tag.log"
  [ -f "$adir/$tag.h5" ] && python3 scripts/analyze_summaries.py --export "$adir/$tag.h5" \
      "$out/summaries_$tag.json"
}
in_tree() {  # TREE NAME CMD...: CMD in the source tree TREE (its own kernels and Warp cache), with the timeout
  local tree name=$2
  tree=$(cd "$1" && pwd)
  shift 2
  [ -e "$tree/escape/kernels" ] || ln -sfn ../kernels "$tree/escape/kernels"
  (cd "$tree" && PYTHONPATH="${SITE:-}:$tree" WARP_CACHE_PATH="/tmp/warpcache-$name" timeout "$limit" "$@")
}
has precision && sweep precision
has precision-ratio && sweep precision precision_ratio 'ratio-*'
has precision-poisson && sweep precision precision_poisson 'poisson-*'
# any groups: PRECISION_ONLY='ratio-r0.000,ratio-r1.000' PRECISION_TAG=r0_r1 ... precision-only
has precision-only && sweep precision "precision_${PRECISION_TAG:?}" "${PRECISION_ONLY:?}"
has dt && sweep precision_dt
# what the run of 2026-12-21 left (scripts/precision_rest.toml, precision_dt_rest.toml)
has precision-rest && sweep precision_rest
has dt-rest && sweep precision_dt_rest
has transition && sweep transition_s_minus_gpu
has laws && sweep laws_gpu "laws_gpu${LAWS_TAG:+_$LAWS_TAG}" "${LAWS_ONLY:-}"
# S/theta = 3..11 of every law group (scripts/laws_gpu_core.toml, 28% of the full spec's cost)
has laws-core && sweep laws_gpu_core
# its groups $LAWS_ONLY only (e.g. 'laws-exponential-*' after a kernel change), into laws_gpu_core_$LAWS_TAG.h5
has laws-core-only && sweep laws_gpu_core "laws_gpu_core_${LAWS_TAG:?}" "${LAWS_ONLY:?}"
# what the run of 2026-12-22 left of scripts/laws_gpu.toml (scripts/laws_gpu_rest.toml)
has laws-rest && sweep laws_gpu_rest
# what no committed run reached (scripts/laws_gpu_rest2.toml: 24 points of S/theta = 12, 13)
has laws-rest2 && sweep laws_gpu_rest2
# the exponential S/theta = 12, 13 points that laws-core leaves out (scripts/laws_gpu_exponential_tail.toml)
has laws-exponential-tail && sweep laws_gpu_exponential_tail
if has transient; then
  timeout "$limit" python3 benchmarks/transient_bias.py --device cuda --out "$out/transient_bias.json" \
      > "$out/transient_bias.log" 2>&1
  cat "$out/transient_bias.log"
fi
# issue 15's kernel A/B against $AB_BEFORE (default .before: git archive 5a95eff | tar -x -C .before)
if has ab; then
  timeout "$limit" bash benchmarks/ab_gpu.sh "${AB_BEFORE:-.before}" "$out/ab" > "$out/ab.log" 2>&1
  tail -30 "$out/ab.log"
  # one file instead of eight: the device's transfer leaves out files past a count
  tar -czf "$out/ab.tgz" -C "$out" ab && rm -rf "$out/ab"
fi
# issue 14's throughput of every law side by side with Poisson
# (once per register cap in $THROUGHPUT_CAPS, default 64; ESCAPE_MAX_REGISTERS, 0 = none; the
# files of a cap other than 64 end in _cap<N>)
# ($THROUGHPUT_ARGS: more arguments, e.g. '--schemes count --precisions float32')
if has laws-throughput; then
  for cap in ${THROUGHPUT_CAPS:-64}; do
    sfx=""; [ "$cap" != 64 ] && sfx="_cap$cap"
    # shellcheck disable=SC2086
    ESCAPE_MAX_REGISTERS=$cap timeout "$limit" python3 benchmarks/throughput.py --device cuda \
        --laws poisson,bipoisson,exponential,binomial --skip-baselines ${THROUGHPUT_ARGS:-} \
        --out "$out/laws_throughput$sfx.json" > "$out/laws_throughput$sfx.log" 2>&1
    tail -18 "$out/laws_throughput$sfx.log"
  done
fi
# the same for $TREES_LAWS (default exponential) in each tree of $THROUGHPUT_TREES (e.g. '.v9 .v10':
# `git archive <commit> | tar -x -C .v9`), count float32 only: an A/B of kernel versions on one
# warm machine, into laws_throughput_<tree name>.json
if has laws-throughput-trees; then
  for t in ${THROUGHPUT_TREES:?}; do
    name=$(basename "$(cd "$t" && pwd)"); name=laws_throughput_${name#.}
    in_tree "$t" "$name" python3 benchmarks/throughput.py --device cuda --laws "${TREES_LAWS:-exponential}" \
        --skip-baselines --schemes count --precisions float32 --out "$out/$name.json" > "$out/$name.log" 2>&1
    tail -4 "$out/$name.log"
  done
fi
# the laws' rates in their sweeps' own regimes (benchmarks/point_rate.py; docs/laws.md, "Speed of the
# laws in these runs"): the slow binomial f dt > 1 and bipoisson points, with references
# (point-rates-before: the same in the tree $RATES_BEFORE, default .before, e.g. `git archive
# 1fc9e3e | tar -x -C .before && cp benchmarks/point_rate.py .before/benchmarks/`: kernel version
# 8, the one of the 2026-12-22 sweeps; an A/B on one warm machine)
rate_points=${RATE_POINTS:-laws-poisson-r0.6-p08,laws-binomial-tau0.3-r0.6-p06,laws-binomial-tau0.3-r0.6-p08,laws-binomial-tau0.3-r1.0-p08,laws-bipoisson-q0.5-r0.6-p08,laws-bipoisson-q0.5-r1.0-p08,laws-exponential-r0.6-p08}
rates() {  # TREE NAME: benchmarks/point_rate.py of TREE on $rate_points -> $out/NAME.{json,log}
  in_tree "$1" "$2" python3 benchmarks/point_rate.py scripts/laws_gpu.toml "$rate_points" --device cuda \
      --out "$out/$2.json" > "$out/$2.log" 2>&1
  grep particle-steps "$out/$2.log"
}
has point-rates-before && rates "${RATES_BEFORE:-.before}" point_rates_before
has point-rates && rates . point_rates
# the same in each tree of $RATES_TREES (e.g. '.v12 .v14': kernel versions side by side on one machine)
if has point-rates-trees; then
  for t in ${RATES_TREES:?}; do
    name=$(basename "$(cd "$t" && pwd)"); rates "$t" "point_rates_${name#.}"
  done
fi
if has tests; then
  timeout "$limit" python3 -m pytest -q -m cuda -p no:cacheprovider > "$out/cuda_tests.log" 2>&1
  tail -3 "$out/cuda_tests.log"
fi
