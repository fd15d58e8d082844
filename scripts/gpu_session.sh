#!/usr/bin/env bash
# One GPU call of the 2026-12-23 work (issues 30-33): CUDA tests, the ramp kernel's throughput,
# the honest baselines, the inference end to end, the cost model's seconds and Ctrl-C on CUDA,
# the batch engine's sweep rate.
#
#   bash scripts/gpu_session.sh OUTDIR PHASES
#
# PHASES (comma-separated): tests, batch-tests, ramp, throughput, infer, cost, sweep-rate,
# sweep-rate-ab (a subset of the paper spec batched and one point after the other),
# sweep-rate-precision, junction, infer2 (the inference with the finite-barrier term, and pairs),
# fma-diag (the batched CUDA count float32 runs with and without fast math), fm-throughput (the
# kernel rate with and without fast math), cuda-core-tests (-m cuda of tests/kernels, tests/laws, test_batch*),
# point-rate-table (the Poisson wide table against PTRS and the thresholds), precision-batched
# (scripts/precision.toml through the batch engine, resumable: PRECISION_LIMIT seconds a call), cuda-tests-fast
# (-m "cuda and not slow"), kernel-ab (the kernel rate of a run alone as a batch of one, the escape
# kernel, and without fast math), sweep-ab (escape sweep against sweep_rate.py: benchmarks/sweep_ab.py), archive-write (benchmarks/archive_write.py), thread-cpu (the user
# and system seconds of each thread of escape sweep, and their system calls: benchmarks/thread_cpu.py), repro-cli
# (escape sweep, analyze and figures of the paper spec as a user runs them; REPRO_COLD=1: empty kernel cache), moments-bits (the moments kernel's CUDA bits against c68fb57). FM_REPS: repetitions of fm-throughput (default 2).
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
if has batch-tests; then
  stamp batch-tests
  timeout 420 python3 -m pytest -q -m cuda -p no:cacheprovider tests/sweep/test_batch.py tests/kernels/test_kernel_digest.py \
    tests/kernels/test_simulate.py > "$out/cuda_batch_tests.log" 2>&1
  tail -4 "$out/cuda_batch_tests.log"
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
if has infer2; then
  # the end-to-end inference at seven DeltaU/theta (the finite-barrier term needs 3+ theta a sign),
  # the points kept as CSV files; then 40 independent binomial pairs of 128 particles (batched)
  stamp infer2
  timeout 420 python3 scripts/infer_e2e.py --device cuda --events 200000 --dU-over-theta 4,4.5,5,5.5,6,6.5,7 \
    --barrier per-sign --out-dir /tmp/infer_e2e2 > "$out/infer_e2e_gpu_barrier.json" 2> "$out/infer2.log"
  cp /tmp/infer_e2e2/*.csv "$out/"
  tail -3 "$out/infer2.log"; head -c 600 "$out/infer_e2e_gpu_barrier.json"; echo
  timeout 240 python3 scripts/infer_e2e.py --device cuda --pairs 40 --batch --events 6000 --particles 128 \
    --dU-over-theta 4 --out-dir /tmp/infer_pairs > "$out/infer_pairs_gpu.json" 2>> "$out/infer2.log"
  tail -c 400 "$out/infer_pairs_gpu.json"; echo
fi
if has fma-diag; then
  # is CUDA fast math (approximate division/sqrt, FMA contraction) why batched count float32 runs
  # differ from their runs alone? The strict xfails run as plain tests (--runxfail), with and without
  stamp fma-diag
  for fm in 1 0; do
    ESCAPE_FAST_MATH=$fm timeout 240 python3 -m pytest -q -m cuda --runxfail -p no:cacheprovider \
      tests/sweep/test_batch.py -k "count-f32" > "$out/fma_diag_fast_math_$fm.log" 2>&1
    echo "ESCAPE_FAST_MATH=$fm: $(tail -1 "$out/fma_diag_fast_math_$fm.log")"
  done
fi
if has fm-throughput; then
  # the kernel rate with and without CUDA fast math (float32, both schemes, 2^23 particles,
  # no baselines), alternated twice so that clock drift shows
  stamp fm-throughput
  for rep in $(seq 1 "${FM_REPS:-2}"); do
    for fm in 1 0; do
      ESCAPE_FAST_MATH=$fm timeout 200 python3 benchmarks/throughput.py --device cuda --reps 5 \
        --precisions float32 --skip-baselines --out "$out/throughput_fast_math_${fm}_rep$rep.json" \
        > "$out/throughput_fast_math_${fm}_rep$rep.log" 2>&1
      echo "ESCAPE_FAST_MATH=$fm rep $rep:"; tail -4 "$out/throughput_fast_math_${fm}_rep$rep.log"
    done
  done
fi
if has kernel-ab; then
  # the standard kernel rate (float32, both schemes, 2^23 particles, no baselines) of a run alone
  # as a batch of one run (the default), through the escape kernel itself, and as a batch of one
  # without fast math; alternated FM_REPS times so that clock drift shows
  stamp kernel-ab
  for rep in $(seq 1 "${FM_REPS:-2}"); do
    for cfg in batched:1 kernel:1 batched:0; do
      alone=${cfg%:*} fm=${cfg#*:}
      ESCAPE_CUDA_ALONE=$alone ESCAPE_FAST_MATH=$fm timeout 200 python3 benchmarks/throughput.py --device cuda \
        --reps 5 --precisions float32 --skip-baselines --out "$out/throughput_${alone}_fm${fm}_rep$rep.json" \
        > "$out/throughput_${alone}_fm${fm}_rep$rep.log" 2>&1
      echo "ESCAPE_CUDA_ALONE=$alone ESCAPE_FAST_MATH=$fm rep $rep:"; tail -4 "$out/throughput_${alone}_fm${fm}_rep$rep.log"
    done
  done
fi
if has cuda-tests-fast; then
  # every CUDA copy of the default run's device tests (-m "cuda and not slow")
  stamp cuda-tests-fast
  timeout 330 python3 -m pytest -q -m "cuda and not slow" -p no:cacheprovider > "$out/cuda_tests_fast.log" 2>&1
  tail -8 "$out/cuda_tests_fast.log"
fi
if has moments-bits; then
  # the moments kernel on CUDA: this tree against c68fb57 (before issue 34's kernel refactors),
  # the same call; needs .device-wheels/c68.tar (git archive -o .device-wheels/c68.tar c68fb57
  # escape kernels) carried
  stamp moments-bits
  rm -rf /tmp/c68 && mkdir -p /tmp/c68 && tar -xf .device-wheels/c68.tar -C /tmp/c68 && ln -sfn ../kernels /tmp/c68/escape/kernels
  for tree in "$PWD" /tmp/c68; do
    (cd "$tree" && PYTHONPATH="$tree:${PYTHONPATH}" python3 -c "
import hashlib, escape.moments as m
a = m.stationary_moments(omega2=1.3, alpha=0.5, D=0.02, lam=0.4, rate=0.6, sign=-1, dt=0.05, scheme='count',
                         precision='float32', particles=4096, t_burn=20, t_sample=40, stride=3, seed=9, device='cuda')
print(m.__file__, hashlib.sha256(a.tobytes()).hexdigest())") 2>&1 | tail -1
  done | tee "$out/moments_bits.txt"
fi
if has cuda-core-tests; then
  stamp cuda-core-tests
  timeout 400 python3 -m pytest -q -m cuda -p no:cacheprovider tests/kernels tests/laws tests/sweep/test_batch.py \
    tests/sweep/test_batch_poisson_table.py > "$out/cuda_core_tests.log" 2>&1
  tail -6 "$out/cuda_core_tests.log"
fi
if has point-rate-table; then
  # the Poisson count's wide table against PTRS (>= 10 pulses per step) and against the
  # thresholds (below 10; the crossover near 2, where the table starts), same card, same call,
  # with the standard count float32 rate
  stamp point-rate-table
  timeout 300 python3 benchmarks/point_rate.py scripts/paper.toml \
    poisson-invI1-p00,poisson-invI2-p00,poisson-invI5-p00,poisson-invI5-p06,poisson-invI8-p00,poisson-invI8-p03,poisson-invI12-p06,poisson-invI16-p06 \
    --device cuda --compare-table --standard --out "$out/point_rate_table.json" > "$out/point_rate_table.log" 2>&1
  tail -16 "$out/point_rate_table.log"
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
  # SWEEP_RATE_POINTS: the points of --point-rates (default six; "none": no point rates)
  pr=${SWEEP_RATE_POINTS:-fig2-p00,ratio-r1.000-m03,poisson-invI1-p00,poisson-invI5-p05,poisson-invI20-p01,poisson-invI120-m00}
  timeout "${SWEEP_RATE_LIMIT:-560}" python3 benchmarks/sweep_rate.py scripts/paper.toml --device cuda \
    $([ "$pr" = none ] || echo "--point-rates $pr") --out "$out/sweep_rate_paper.json" > "$out/sweep_rate.log" 2>&1
  tail -6 "$out/sweep_rate.log"
fi
if has sweep-rate-ab; then
  stamp sweep-rate-ab
  for eng in batch no-batch; do
    flag=$([ $eng = no-batch ] && echo --no-batch)
    timeout 280 python3 benchmarks/sweep_rate.py scripts/paper.toml --device cuda $flag --skip-analysis \
      --only 'fig2*,ratio-r0.600' --archive /tmp/ab_$eng.h5 --out "$out/sweep_rate_ab_$eng.json" \
      > "$out/sweep_rate_ab_$eng.log" 2>&1
    tail -2 "$out/sweep_rate_ab_$eng.log"
  done
  python3 - <<'PY' > "$out/sweep_rate_ab_compare.txt" 2>&1
from escape import archive
a, b = "/tmp/ab_batch.h5", "/tmp/ab_no-batch.h5"
ids = archive.list_runs(a)
assert ids == archive.list_runs(b), "different runs"
same = sum(bool((archive.read_run(a, i).escape_times == archive.read_run(b, i).escape_times).all()
                and archive.read_run(a, i).events == archive.read_run(b, i).events) for i in ids)
print(f"{same} of {len(ids)} runs bit-identical batched and one point after the other")
PY
  cat "$out/sweep_rate_ab_compare.txt"
fi
if has junction; then
  stamp junction
  timeout 560 python3 scripts/junction_signature.py --device cuda --json "$out/junction_signature.json" \
    --figure "$out/junction_signature.png" 2> "$out/junction_signature.log"
  tail -25 "$out/junction_signature.log"
fi
if has sweep-rate-precision; then
  stamp sweep-rate-precision
  timeout 560 python3 benchmarks/sweep_rate.py scripts/precision.toml --device cuda \
    --out "$out/sweep_rate_precision.json" > "$out/sweep_rate_precision.log" 2>&1
  tail -6 "$out/sweep_rate_precision.log"
fi
if has sweep-ab; then
  # escape sweep against sweep_rate.py on the same spec, each in a fresh process (plain, with the
  # rounds recorded, after the standard benchmark, with the memory pool kept, sweep_rate.py
  # itself): run_sweep seconds, user and system CPU seconds, slow module loads, the frames the
  # threads were in; SWEEP_AB_ONLY (default ratio-*), SWEEP_AB_LIMIT seconds a variant (default
  # 150), SWEEP_AB_VARIANTS (default all five)
  stamp sweep-ab
  python3 benchmarks/sweep_ab.py scripts/paper.toml --device cuda --out "$out/sweep_ab" \
    --only "${SWEEP_AB_ONLY:-ratio-*}" --limit "${SWEEP_AB_LIMIT:-150}" \
    --variants "${SWEEP_AB_VARIANTS:-plain,rounds,warm,pool,rate}" > "$out/sweep_ab.log" 2>&1
  grep -E "^(plain|rounds|warm|pool|rate) " "$out/sweep_ab.log"
fi
if has archive-write; then
  # one run's archive write (2*10^6 escapes) by filter, and the archive's own writer with the times
  # through HDF5's pipeline and on escape.archive._chunks' thread pool
  stamp archive-write
  timeout 200 python3 benchmarks/archive_write.py --out "$out/archive_write.json" > "$out/archive_write.log" 2>&1
  tail -7 "$out/archive_write.log"
fi
if has thread-cpu; then
  # the CPU seconds of each thread of escape sweep (user, system) and the system calls they sit in
  # (benchmarks/thread_cpu.py: /proc sampled, no tracer); THREAD_CPU_ONLY (default ratio-*),
  # THREAD_CPU_LIMIT seconds (default 90)
  stamp thread-cpu
  rm -f /tmp/thread_cpu.h5
  python3 benchmarks/thread_cpu.py --out "$out/thread_cpu.json" --limit "${THREAD_CPU_LIMIT:-90}" -- \
    python3 -m escape sweep scripts/paper.toml --only "${THREAD_CPU_ONLY:-ratio-*}" --out /tmp/thread_cpu.h5 \
    --device cuda --no-progress > "$out/thread_cpu.log" 2>&1
  rm -f /tmp/thread_cpu.h5
  tail -8 "$out/thread_cpu.log"
fi
if has repro-cli; then
  # the whole reproduction as a user types it: escape sweep, analyze, figures of scripts/paper.toml
  # (REPRO_COLD=1: the Warp kernel cache emptied first, as on a fresh machine), each timed
  stamp repro-cli
  [ "${REPRO_COLD:-0}" = 1 ] && rm -rf "$HOME/.cache/warp"
  rm -rf /tmp/repro.h5 /tmp/repro_figs
  S0=$SECONDS
  ( time timeout 400 python3 -m escape sweep scripts/paper.toml --out /tmp/repro.h5 --device cuda --no-progress ) \
    > "$out/repro_sweep.log" 2>&1; rc1=$?; S1=$SECONDS
  ( time python3 -m escape analyze /tmp/repro.h5 ) > "$out/repro_analyze.log" 2>&1; rc2=$?; S2=$SECONDS
  ( time python3 -m escape figures /tmp/repro.h5 --out /tmp/repro_figs ) > "$out/repro_figures.log" 2>&1; rc3=$?
  S3=$SECONDS
  echo "sweep $((S1-S0)) s (exit $rc1), analyze $((S2-S1)) s (exit $rc2), figures $((S3-S2)) s (exit $rc3)," \
    "whole $((S3-S0)) s (REPRO_COLD=${REPRO_COLD:-0})" | tee "$out/repro_summary.txt"
  tail -5 "$out/repro_sweep.log"
fi
if has precision-batched; then
  # scripts/precision.toml through the batch engine (the CUDA default) into $HOME/precision_batched.h5,
  # resumed if there; stopped by SIGINT before the call's limit (finished points are kept, points in
  # flight start again next time); the summaries exported for scripts/analyze_summaries.py
  stamp precision-batched
  a=$HOME/precision_batched.h5
  resume=$([ -f "$a" ] && echo --resume)
  ( time timeout -s INT "${PRECISION_LIMIT:-540}" python3 -m escape sweep scripts/precision.toml --out "$a" \
      --device cuda --no-progress $resume ) > "$out/precision_batched.log" 2>&1
  echo "exit status $?" >> "$out/precision_batched.log"
  python3 scripts/analyze_summaries.py --export "$a" "$out/summaries_precision_batched.json" \
    >> "$out/precision_batched.log" 2>&1
  python3 -m escape info "$a" 2>&1 | tail -3 >> "$out/precision_batched.log"
  tail -8 "$out/precision_batched.log"
fi
stamp done
