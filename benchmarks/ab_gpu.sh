#!/usr/bin/env bash
# Kernel A/B on one GPU in one run: this working tree ("after") against another tree ("before",
# e.g. `git archive REV | tar -x -C DIR`), same card, same warm machine.
#
#   bash benchmarks/ab_gpu.sh BEFORE_TREE OUTDIR
#
# For each tree: benchmarks/throughput.py (2^23 particles, 2000 steps per launch, 5 reps,
# both schemes and precisions, no baselines) and this tree's benchmarks/escape_digest.py
# (fixed-seed escape-time digests: equal lines = the same arithmetic). Writes OUTDIR/
# throughput_{before,after}.json/.log, digest_{before,after}.txt and prints the tables and the
# digest diff. THROUGHPUT_ARGS (default "--reps 5") replaces the repetition options, e.g.
# "--reps 3 --schemes count" for a short A/B. Needs warp-lang importable through $SITE (e.g. $HOME/site). DEVICE=cpu (and PY=
# a venv's python): a smoke run without a GPU.
set -u
before=$(cd "${1:?usage: ab_gpu.sh BEFORE_TREE OUTDIR}" && pwd)
out=${2:?usage: ab_gpu.sh BEFORE_TREE OUTDIR}
after=$(cd "$(dirname "$0")/.." && pwd)
py=${PY:-python3}
rc=0
mkdir -p "$out"
nvidia-smi -L 2>/dev/null || echo "no nvidia-smi (DEVICE=${DEVICE:-cuda})"
for side in before after; do
  tree=$before; [ "$side" = after ] && tree=$after
  # the tree's own kernels as escape.kernels (by file, not by import: an editable install of the
  # other tree would answer the import with its kernels)
  [ -e "$tree/escape/kernels" ] || [ "$tree" = "$after" ] || ln -sfn ../kernels "$tree/escape/kernels"
  run() { (cd "$tree" && PYTHONPATH="${SITE:-}:$tree" WARP_CACHE_PATH="/tmp/warpcache-$side" PYTHONUNBUFFERED=1 "$@"); }
  echo "== $side: throughput"
  # shellcheck disable=SC2086
  run "$py" benchmarks/throughput.py --device "${DEVICE:-cuda}" ${THROUGHPUT_ARGS:---reps 5} --skip-baselines \
      --out "$out/throughput_$side.json" > "$out/throughput_$side.log" 2>&1 || rc=1
  tail -5 "$out/throughput_$side.log"
  run "$py" "$after/benchmarks/escape_digest.py" --device "${DEVICE:-cuda}" > "$out/digest_$side.txt" 2> "$out/digest_$side.err" || rc=1
done
echo "== digests (before | after)"
if diff "$out/digest_before.txt" "$out/digest_after.txt" > /dev/null; then
  echo "identical:"; cat "$out/digest_after.txt"
else
  diff "$out/digest_before.txt" "$out/digest_after.txt"; rc=1
fi
exit $rc
