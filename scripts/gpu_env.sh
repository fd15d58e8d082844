# Sourced by the GPU drivers (scripts/gpu_reproduce.sh, scripts/gpu_precision.sh) from the
# repository root, after they set $out (output folder) and $phases (",a,b,"): makes $out,
# makes escape.kernels importable without an install (the folder kernels/ is mapped as
# escape.kernels by the package-dir mapping; here a link stands in), sets unbuffered Python
# with the repository on PYTHONPATH, defines has PHASE, and names the card.
mkdir -p "$out"
python3 -c "import escape.kernels.rng" 2>/dev/null || ln -sfn ../kernels escape/kernels
export PYTHONPATH="${PYTHONPATH:-}:$PWD" PYTHONUNBUFFERED=1
has() { [[ "$phases" == *",$1,"* ]]; }
nvidia-smi -L
