#!/usr/bin/env bash
# The networks on one GPU: proprio's burn Vulkan backend against PyTorch CUDA, same windows,
# same machine (issue 13). Trains each network (FC-NN, LSTM, TCN; the paper's architectures)
# on OpenHand-shaped windows (100 steps x 4 channels, 8 classes) and prints windows per second
# and one-window latency for both, side by side as a ratio (> 1: proprio faster).
#
#   bench/gpu.sh                      # build (release, --features vulkan) and run
#   PROPRIO_GPU_BENCH_BIN=FILE bench/gpu.sh   # run a bench binary built elsewhere
#   bench/gpu.sh --build-only         # build here, print the binary's path, run nothing
#
# Environment: PROPRIO_PYTHON (a Python with torch built for CUDA; default python3),
# PROPRIO_BENCH_WINDOWS (default 4096: a GPU needs more work per epoch than a CPU),
# PROPRIO_BENCH_EPOCHS (2), PROPRIO_BENCH_REPS (100), PROPRIO_BENCH_NETS (default all three),
# PROPRIO_GPU_DEVICE (burn's device, default vulkan:0; PyTorch takes cuda:0),
# PROPRIO_GPU_TIMEOUT (seconds for the whole run, default 420: the issue's budget is 8 minutes),
# PROPRIO_GPU_FEATURE (the build's backend feature: vulkan, SPIR-V kernels, the default; or wgpu,
# WGSL kernels, the path tested on lavapipe: crates/neural/README.md, "Backends").
# Needs an NVIDIA driver with its Vulkan ICD (libvulkan1); without PyTorch the burn side runs
# alone and the PyTorch columns read NaN.
set -euo pipefail
cd "$(dirname "$0")/.."

build() {
    # The bench target, built once; cargo prints the executable's path as JSON.
    cargo bench -p proprio-neural --features "${PROPRIO_GPU_FEATURE:-vulkan}" --bench networks --no-run \
        --message-format json 2>/dev/null |
        python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "networks":
        print(m["executable"])' | tail -n 1
}

if [ "${1:-}" = "--build-only" ]; then
    build
    exit 0
fi

bin=${PROPRIO_GPU_BENCH_BIN:-}
if [ -z "$bin" ]; then
    echo "building the bench (release, --features ${PROPRIO_GPU_FEATURE:-vulkan}) ..." >&2
    bin=$(build)
fi
[ -x "$bin" ] || { echo "error: no bench binary at '$bin' (build with: bench/gpu.sh --build-only)" >&2; exit 2; }

if command -v nvidia-smi >/dev/null 2>&1; then
    echo "GPU: $(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | head -n 1)"
else
    echo "warning: nvidia-smi not found: is this an NVIDIA GPU machine?" >&2
fi
if command -v vulkaninfo >/dev/null 2>&1; then
    vulkaninfo --summary 2>/dev/null | grep -E "deviceName|driverName" | sed 's/^ */Vulkan: /' || true
fi
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), $(nproc) cores; $(date -u '+%Y-%m-%d %H:%M UTC')"

export PROPRIO_BENCH_DEVICE=${PROPRIO_GPU_DEVICE:-vulkan:0}
case $PROPRIO_BENCH_DEVICE in
    vulkan) torch_device=cuda:0 ;;
    vulkan:*) torch_device=cuda:${PROPRIO_BENCH_DEVICE#vulkan:} ;;
    *) torch_device=cpu ;; # PROPRIO_GPU_DEVICE=cpu: the script's own check on a machine without a GPU
esac
export PROPRIO_BENCH_TORCH_DEVICE=${PROPRIO_BENCH_TORCH_DEVICE:-$torch_device}
export PROPRIO_BENCH_TORCH_SCRIPT=$PWD/bench/pytorch_networks.py
export PROPRIO_BENCH_WINDOWS=${PROPRIO_BENCH_WINDOWS:-4096}
export PROPRIO_BENCH_EPOCHS=${PROPRIO_BENCH_EPOCHS:-2}
export PROPRIO_BENCH_REPS=${PROPRIO_BENCH_REPS:-100}
timeout "${PROPRIO_GPU_TIMEOUT:-420}" "$bin" --bench
