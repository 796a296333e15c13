#!/usr/bin/env bash
# Rerun the thesis's experiment's reproduction into docs/results/ (25-30 minutes on 2 cores).
# Every run is seeded; rerunning gives the same summary.json and report.md (only the records'
# Unix time stamps differ). JOBS=N sets the worker processes (results do not depend on it).
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-osmesa}"
R=docs/results
J="--jobs ${JOBS:-2}"
WB="--config $R/whole_belt.toml"
CS="--config $R/clock_stopped.toml"  # bit-reproducible: the clock stops while the software computes
# Only this script's own outputs are removed (records files are never overwritten otherwise).
rm -rf "$R/simple" "$R/complex" "$R/simple_thesis" "$R/complex_thesis" "$R/simple_gripper_faults" "$R/simple_all_faults" \
       "$R/stability_data" "$R/stability" "$R/gate_off" "$R/gate_on"
# The code the results come from (a modified working tree is noted).
{ git rev-parse --short HEAD; git status --porcelain --untracked-files=no -- bt_grasp behaviours drivers trees \
    | sed 's/^/modified: /'; } > "$R/commit.txt" 2>/dev/null || true

# 1. The comparative experiment (thesis 5.3): 5 simple objects x 4 areas x 5 trials, both methods.
bt-grasp experiment $CS --method both --objects simple --trials-per-area 5 --seed 0 --no-gate $J --out $R/simple
# 2. The complex set, both methods.
bt-grasp experiment $CS --method both --objects complex --trials-per-area 5 --seed 0 --no-gate $J --out $R/complex
# 2b. The thesis's own planner on the same trials (the novel planner against it, object set by set).
bt-grasp experiment $CS --method thesis --objects simple --trials-per-area 5 --seed 0 --no-gate $J --out $R/simple_thesis
bt-grasp experiment $CS --method thesis --objects complex --trials-per-area 5 --seed 0 --no-gate $J --out $R/complex_thesis
# 3. The thesis's remaining failure mode injected: the gripper does not close 10% of the time.
bt-grasp experiment $CS --method both --objects simple --trials-per-area 5 --seed 0 --no-gate $J \
    --faults gripper_no_close=0.1 --out $R/simple_gripper_faults
# 3b. Every fault of the simulated cell at once (not in the thesis): the tree's recoveries.
bt-grasp experiment $CS --method both --objects simple --trials-per-area 5 --seed 0 --no-gate $J \
    --faults gripper_no_close=0.1,slip=0.05,taxel_dropout=0.05,camera_drop=0.05,arm_reflex=0.02 \
    --out $R/simple_all_faults
# 4. Stability data: every object over the whole belt (past the reach), gripper faults on.
bt-grasp experiment $WB --method both --objects all --trials-per-area 3 --seed 0 --no-gate $J \
    --faults gripper_no_close=0.1 --out $R/stability_data
# 5. The stability model trained on the cell's own records (runs 1-4), thesis grid and split.
mkdir -p $R/stability
bt-grasp train $R/simple/records.csv $R/complex/records.csv $R/simple_gripper_faults/records.csv \
    $R/stability_data/records.csv --seed 0 --out $R/stability/model.btgs | tee $R/stability/train.txt
# 6. The gate's effect on fresh trials (seed 1): what it would refuse of ungated attempts,
#    then the same trials gated.
bt-grasp experiment $WB --method novel --objects all --trials-per-area 3 --seed 1 --no-gate $J \
    --faults gripper_no_close=0.1 --evaluate-gate $R/stability/model.btgs --out $R/gate_off
bt-grasp experiment $WB --method novel --objects all --trials-per-area 3 --seed 1 $J \
    --faults gripper_no_close=0.1 --model $R/stability/model.btgs --out $R/gate_on
# 7. The trained model becomes the bundled default gate, with the records it was trained on
#    (bt_grasp.stability.default_model refits from them under another scikit-learn).
python - "$R" <<'PY'
import shutil, sys
from pathlib import Path
from bt_grasp.records import RecordWriter, read_records
R = Path(sys.argv[1]); data = Path("bt_grasp/data")
runs = ["simple", "complex", "simple_gripper_faults", "stability_data"]
(data / "stability_records.csv").unlink(missing_ok=True)
with RecordWriter(data / "stability_records.csv") as w:
    for run in runs:
        w.extend(read_records(R / run / "records.csv"))
shutil.copy(R / "stability" / "model.btgs", data / "stability_model.btgs")
shutil.copy(R / "stability" / "model.png", data / "stability_model.png")
PY
# 8. The index page.
python "$R/make_index.py"
