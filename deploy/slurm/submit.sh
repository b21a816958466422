#!/bin/bash
# Submit a dataset build as a Slurm array and its merge job, which runs when every task has
# ended (a dependency); prints the two job ids.
#   deploy/slurm/submit.sh --out /shared/data/v3-256 --scenes 500 --tasks 64 [--recipe v3]
#                          [--seed 0] [-- more datagen build options] [--sbatch "more sbatch options"]
# The checkout (with its .venv, .cache/hdri and anny's cache) must be on storage every node
# sees; see docs/scale.md.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
out="" scenes="" tasks="" recipe=default seed=0 extra=() sbatch_args=()
while [ $# -gt 0 ]; do
    case "$1" in
        --out) out=$2; shift 2 ;;
        --scenes) scenes=$2; shift 2 ;;
        --tasks) tasks=$2; shift 2 ;;
        --recipe) recipe=$2; shift 2 ;;
        --seed) seed=$2; shift 2 ;;
        --sbatch) read -r -a sbatch_args <<< "$2"; shift 2 ;;
        --) shift; extra=("$@"); break ;;
        *) echo "submit.sh: unknown option $1 (see the comment at the top)" >&2; exit 2 ;;
    esac
done
[ -n "$out" ] && [ -n "$scenes" ] && [ -n "$tasks" ] || { echo "submit.sh: give --out, --scenes and --tasks" >&2; exit 2; }
[ "$tasks" -ge 1 ] && [ "$tasks" -le "$scenes" ] || { echo "submit.sh: --tasks must be 1..--scenes ($scenes)" >&2; exit 2; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
common="ALL,P2R_REPO=$repo,P2R_OUT=$out,P2R_SCENES=$scenes,P2R_TASKS=$tasks,P2R_RECIPE=$recipe,P2R_SEED=$seed"
array=$(sbatch --parsable --array="0-$((tasks - 1))" --chdir "$out" "${sbatch_args[@]}" \
    --export="$common,P2R_BUILD_ARGS=${extra[*]:-}" "$here/build.sbatch")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterany:$array" --chdir "$out" "${sbatch_args[@]}" \
    --export="$common" "$here/merge.sbatch")
echo "build array $array, merge $merge"
