#!/bin/bash
# After the build's array: every shard's checksums checked (`datagen verify`) and the merged
# manifest written (ROOT/dataset-manifest.json: every scene, its shard, its content
# checksum). Fails, naming them, when scenes are missing; resubmit the array to finish them.
#SBATCH --job-name=p2r-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --output=p2r-merge-%j.log
set -euo pipefail
: "${P2R_REPO:?}" "${P2R_OUT:?}" "${P2R_SCENES:?}"
cd "$P2R_REPO"
exec "${P2R_VENV:-$P2R_REPO/.venv}/bin/datagen" verify "$P2R_OUT" --manifest --scenes "$P2R_SCENES"
