#!/usr/bin/env bash
# The cluster experiment: K = 1, 2, 4 MPI ranks on localhost (oversubscribed where there are
# fewer cores), each image size and snapshot interval; reports throughput, snapshot traffic,
# rank 0's receive+republish cost, publish-to-merge latency and merge cost.
#
#   scripts/cluster-experiment.sh [--ranks 1,2,4] [--sizes 64x64,256x256,512x512]
#                                 [--intervals 250,1000] [--time 10s] [--out scripts/results]
#
# Builds with `--features mpi` (needs libopenmpi-dev, openmpi-bin, libclang-dev). Writes
# OUT/cluster.csv and OUT/cluster.md and prints the Markdown table.
set -eu
ranks=1,2,4
sizes=64x64,256x256,512x512
intervals=250,1000
time=10s
root=$(cd "$(dirname "$0")/.." && pwd)
out=$root/scripts/results
while [ $# -gt 0 ]; do
    case "$1" in
    --ranks) ranks=$2; shift 2 ;;
    --sizes) sizes=$2; shift 2 ;;
    --intervals) intervals=$2; shift 2 ;;
    --time) time=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h | --help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "cluster-experiment: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done
mkdir -p "$out"
(cd "$root" && cargo build --release --features mpi --quiet)
bin=$root/target/release/imphoton
root_flag=""
[ "$(id -u)" -eq 0 ] && root_flag=--allow-run-as-root
cores=$(nproc)
work=$(mktemp -d "${TMPDIR:-/tmp}/imphoton-cluster.XXXXXX")
trap 'rm -rf "$work"' EXIT

# "4.09 Mrays/s" → 4090000
si() { awk -v v="$1" -v u="$2" 'BEGIN { m = 1; if (u ~ /^k/) m = 1e3; if (u ~ /^M/) m = 1e6; if (u ~ /^G/) m = 1e9; printf "%.0f", v * m }'; }

csv=$out/cluster.csv
echo "ranks,size,interval_ms,rays_per_s,phases,messages,megabytes,receive_ms,latency_ms,merges,merge_ms" >"$csv"
md=$out/cluster.md
{
    echo "Measured $(date -u +%Y-%m-%d) on localhost: $(lscpu | sed -n 's/^Model name: *//p' | head -n 1), $cores CPU(s); $time per run."
    echo
    echo "| ranks | image | snapshot interval | throughput | snapshots to rank 0 | traffic | receive+republish | latency | merge |"
    echo "|---:|---|---:|---:|---:|---:|---:|---:|---:|"
} >"$md"
for k in ${ranks//,/ }; do
    bind=()
    [ "$k" -gt "$cores" ] && bind=(--bind-to none)
    for size in ${sizes//,/ }; do
        for interval in ${intervals//,/ }; do
            log=$work/run-$k-$size-$interval.log
            # mpirun's output forwarding has been seen to drop rank 0's last stdout line
            # (about one run in twenty): such a run is repeated, and says so.
            rendered=""
            for attempt in 1 2 3; do
                mpirun $root_flag --oversubscribe "${bind[@]}" -np "$k" "$bin" render --cluster \
                    --resolution "$size" --time "$time" --snapshot-interval-ms "$interval" \
                    --no-png --no-checkpoint -o "$work/out.exr" >"$log" 2>&1 || {
                    echo "cluster-experiment: mpirun -np $k failed; see below" >&2
                    cat "$log" >&2
                    exit 1
                }
                rendered=$(grep '^rendered ' "$log") && break
                echo "cluster-experiment: mpirun -np $k, $size: no summary line (attempt $attempt); again" >&2
            done
            [ -n "$rendered" ] || { cat "$log" >&2; exit 1; }
            phases=$(echo "$rendered" | sed -n 's/^rendered [^:]*: \([0-9]*\) phases.*/\1/p')
            rate=$(echo "$rendered" | sed -n 's/.*(\([0-9.]*\) \([kMG]*\)rays\/s).*/\1 \2/p')
            rays=$(si ${rate% *} "${rate#* }")
            traffic=$(grep 'cluster traffic' "$log" | sed 's/.*cluster traffic: //')
            msgs=$(echo "$traffic" | sed -n 's/^\([0-9]*\) snapshot.*/\1/p')
            mb=$(echo "$traffic" | sed -n 's/.* \([0-9.]*\) MB.*/\1/p')
            recv=$(echo "$traffic" | sed -n 's/.* \([0-9.]*\) ms receive.*/\1/p')
            lat=$(echo "$traffic" | sed -n 's/.* \([0-9.]*\) ms latency.*/\1/p')
            merges=$(echo "$traffic" | sed -n 's/.*; \([0-9]*\) merges.*/\1/p')
            merge=$(echo "$traffic" | sed -n 's/.*merges, \([0-9.]*\) ms each.*/\1/p')
            echo "$k,$size,$interval,$rays,$phases,$msgs,$mb,$recv,$lat,$merges,$merge" >>"$csv"
            printf '| %s | %s | %s ms | %s Mrays/s | %s | %s MB | %s ms | %s ms | %s ms |\n' \
                "$k" "$size" "$interval" "$(awk -v r="$rays" 'BEGIN { printf "%.2f", r / 1e6 }')" \
                "$msgs" "$mb" "$recv" "$lat" "$merge" >>"$md"
            echo "cluster-experiment: $k rank(s), $size, every $interval ms: $(tail -n 1 "$csv")" >&2
        done
    done
done
echo >>"$md"
echo "Latency: a worker's publish on its rank to rank 0's republish (one host, one clock)." >>"$md"
cat "$md"
