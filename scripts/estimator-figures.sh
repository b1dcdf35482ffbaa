#!/usr/bin/env bash
# Regenerates the figures of the estimator issue (README, "The estimator: measured") into
# scripts/results/estimator/: the Cornell convergence of the `mis` estimator, the paper's
# (`seed`) and the path tracer; the glass-sphere caustic; two seeds of the light-guide booth
# against each other; the room lit through a window against a long path-traced render; the
# halting of `--target-error`; and the speed and memory per image size with 4K stops.
#
#   scripts/estimator-figures.sh [--cornell-time 1200s] [--interior-reference 600s] [--steps 1,2,3,4,5,6]
#
# --steps runs only the numbered parts (as listed below), e.g. `--steps 3,4` for the booth and the
# interior.
#
# About 90 minutes with the defaults (the Cornell study alone 3 × 20 minutes). Run it on an
# otherwise idle machine; the load average is printed before and after.
set -eu
cornell_time=1200s
interior_reference=600s
steps=1,2,3,4,5,6
while [ $# -gt 0 ]; do
    case "$1" in
    --cornell-time) cornell_time=$2; shift 2 ;;
    --interior-reference) interior_reference=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    -h | --help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "estimator-figures: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done
step() { case ",$steps," in *",$1,"*) return 0 ;; *) return 1 ;; esac; }
root=$(cd "$(dirname "$0")/.." && pwd)
out=$root/scripts/results/estimator
mkdir -p "$out"
cd "$root"
cargo build --release --quiet
bin=$root/target/release/imphoton
echo "== $(date -u +%FT%TZ) $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2) ($(nproc) CPUs), load average before: $(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$out/machine.txt"

# 1. The Cornell box: time to 10 / 5 / 2 / 1 % and the slopes, three methods.
if step 1; then
    "$bin" convergence --methods imphoton,seed,path --time "$cornell_time" --out "$out/cornell" -q
    cat "$out/cornell/convergence.md"
fi

# 2. The glass-sphere caustic (48², against its reference).
if step 2; then
    "$bin" convergence scenes/caustic-sphere/scene.toml --resolution 48x48 \
        --reference scenes/caustic-sphere/reference-48.exr --reference-noise 0.021 --time 90s \
        --methods imphoton,seed,path --out "$out/caustic" -q
    cat "$out/caustic/convergence.md"
fi

# 3. The light-guide booth: two 60 s renders with different seeds, and their estimate logs,
# estimated in luminance (the metric changes only the estimate: per channel a few LED pixels
# with a colour channel near zero make it jump; README, "The error in luminance").
if step 3; then
    for s in 1 2; do
        "$bin" render scenes/light-guides/scene-d65.toml --time 60s --seed "$s" \
            --error-metric luminance \
            --out "$out/booth-seed$s.exr" --log "$out/booth-seed$s.csv" --no-checkpoint -q
    done
fi

# 4. The room lit through a window: a long path-traced reference, then 30 s of each method.
if step 4; then
    "$bin" render scenes/interior-window/scene.toml --method path --time "$interior_reference" \
        --out "$out/interior-reference.exr" --no-checkpoint -q
    for m in imphoton seed path; do
        case $m in
        imphoton) args="--method imphoton --estimator mis" ;;
        seed) args="--method imphoton --estimator seed" ;;
        path) args="--method path --seed 7" ;;
        esac
        # shellcheck disable=SC2086
        "$bin" render scenes/interior-window/scene.toml $args --time 30s \
            --reference "$out/interior-reference.exr" --out "$out/interior-$m.exr" --no-checkpoint -q
        "$bin" diff "$out/interior-$m.exr" "$out/interior-reference.exr" | tee "$out/interior-$m.txt"
    done
fi

# 5. Halting: --target-error 0.05 on the Cornell box, the true error logged beside it.
if step 5; then
    for s in 1 2 3; do
        "$bin" render --target-error 0.05 --seed "$s" --reference scenes/cornell-box/reference-256.exr \
            --log "$out/halting-seed$s.csv" --out "$out/halting-seed$s.exr" --no-checkpoint -q
    done
fi

# 6. Image size: speed and memory per size, and 15 s renders at 4K (one process and two).
if step 6; then
    "$bin" bench phases --resolutions 256x256,1024x1024,1920x1080,3840x2160 --seconds 15 |
        tee "$out/resolutions.txt"
    "$bin" bench phases --resolutions 256x256,3840x2160 --seconds 15 --estimator seed |
        tee "$out/resolutions-seed.txt"
    "$bin" bench phases --resolutions 256x256,1920x1080,3840x2160 --seconds 10 --threads 1 |
        tee "$out/resolutions-1group.txt"
    for nodes in 1 2; do
        /usr/bin/time -f "wall %e s, peak RSS %M kB" "$bin" render --resolution 3840x2160 --time 15 \
            --nodes "$nodes" --out "$out/4k-nodes$nodes.exr" --no-checkpoint -q 2>&1 |
            tee "$out/4k-nodes$nodes.txt"
    done
fi
echo "== load average after: $(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$out/machine.txt"
