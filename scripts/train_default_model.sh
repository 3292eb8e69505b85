#!/usr/bin/env bash
# Rebuild the bundled default model (src/floorline/assets/default_model.onnx) with floorline's own
# commands on a 2-core CPU, well under 2 hours (measured: see src/floorline/assets/MODEL_CARD.md).
# Usage: scripts/train_default_model.sh [WORK_DIR]   (default: data/default-model)
#
# Round 6: the bundled model was made with FROM_SCRATCH=1 (56 min end to end): `fast` trained from
# scratch on the varied collection, kept only if it beats the bundled model on the held-out training
# worlds' weak labels. Without FROM_SCRATCH, the script reruns round 4's refresh instead: a fine-tune
# from the round-1 weights (L2-SP towards them), kept only if it beats that base.
#   FROM_SCRATCH=1 train from scratch (EPOCHS, default 16); the candidate must beat BASE (default: the
#                  bundled model)
#   BASE=...       without FROM_SCRATCH: the model to refresh (default: the round-1 model, from git history;
#                  `default`: the bundled model, as round 10 did: `BASE=default scripts/train_default_model.sh data/r9`)
#   THIN_WEIGHT=W  without FROM_SCRATCH: loss weight of thin foreground columns (default 1)
#   POLES=P        without FROM_SCRATCH: probability of pasted thin poles per frame (default 0; see
#                  segmentation/poles.py and the model card's round 19)
#   OVERHANGS=P    without FROM_SCRATCH: probability of pasted ellipsoids that overhang their floor
#                  contact, per frame (default 0; see segmentation/overhangs.py and the model card's round 24)
#   FLOOR_GUARD=0|1 without FROM_SCRATCH: ignore near-obstacle floor labels whose colour the frame's other
#                  floor lacks (default 1, as `floorline adapt`; see labeling/floor_guard.py and the model
#                  card's round 28). Rounds 10-25 ran without it: pass FLOOR_GUARD=0 to rebuild them
#   WORKERS=N      worlds collected at once (default 2)
#   FORCE=1        keep the candidate even where benchmarks/select_model.py's column rule rejects it
#                  (round 19 decided by driving on train-split worlds instead; the model card says how)
#
# Round 19's bundled model: POLES=0.5 BASE=default FORCE=1 scripts/train_default_model.sh data/r19
# Round 25's model, a refresh of round 19's (BASE=default now names the bundled model):
#   git show 947e51f:src/floorline/assets/default_model.onnx > r19.onnx
#   FLOOR_GUARD=0 OVERHANGS=0.2 POLES=0.5 BASE=r19.onnx scripts/train_default_model.sh data/r24
# Round 28's bundled model: round 25's recipe with the floor guard, from the same round-19 model:
#   FLOOR_GUARD=1 OVERHANGS=0.2 POLES=0.5 BASE=r19.onnx scripts/train_default_model.sh data/r28
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${1:-data/default-model}
FL=.venv/bin/floorline
PY=.venv/bin/python
EPOCHS=${EPOCHS:-16}
REFRESH_EPOCHS=${REFRESH_EPOCHS:-3}
# loss weight of thin foreground columns in the refresh (segmentation.losses); 1: plain cross-entropy
THIN_WEIGHT=${THIN_WEIGHT:-1}
# pasted thin poles with exact labels (segmentation.poles); 0: off
POLES=${POLES:-0}
# pasted ellipsoids that overhang their floor contact, with exact labels (segmentation.overhangs); 0: off
OVERHANGS=${OVERHANGS:-0}
# the floor guard of the refresh's labels (labeling/floor_guard.py); 1: on, as `floorline adapt` defaults
FLOOR_GUARD=${FLOOR_GUARD:-1}
if [ "$FLOOR_GUARD" = 1 ]; then GUARD_FLAG=--floor-guard; else GUARD_FLAG=--no-floor-guard; fi
# worlds collected at once (the dataset is the same for any number)
WORKERS=${WORKERS:-2}
mkdir -p "$WORK"
# 400 generated training worlds (train split: its own textures, colours and object kinds; office, home,
# corridor and field in turn; per-world texture variants, texture roles swapped, distractors and floor
# decals), 10 frames each: many worlds with few frames each
[ -f "$WORK/train/frames.jsonl" ] || $FL collect --generate 400 --style office,home,corridor,field --seed 5000 --frames-per-world 10 \
    --split train --workers "$WORKERS" --out "$WORK/train"
# 10 unseen test-split worlds for the model card's figures (never used for training or selection)
[ -f "$WORK/test/frames.jsonl" ] || $FL collect --generate 10 --style mixed --seed 1000 --frames-per-world 20 \
    --split test --workers "$WORKERS" --out "$WORK/test"
if [ "${FROM_SCRATCH:-0}" = 1 ]; then
    # weak labels only; validation = held-out training worlds (weak labels); best epoch by validation mIoU
    $FL train "$WORK/train" --model fast --epochs "$EPOCHS" --batch-size 16 --threads 2 --out "$WORK/run"
    CANDIDATE="$WORK/run"
    BASE=${BASE:-default}
    HELD="$WORK/run"
else
    BASE=${BASE:-$WORK/base.onnx}
    # the round-1 model (16 epochs on --style mixed), as bundled until round 4; BASE=default refreshes
    # the bundled model itself (round 10)
    [ "$BASE" = default ] || [ -f "$BASE" ] || git show d98a209:src/floorline/assets/default_model.onnx > "$BASE"
    # the training worlds exactly as `floorline train` would hold them out (val_fraction 0.2, seed 0)
    [ -f "$WORK/train320/frames.jsonl" ] || $PY scripts/split_dataset_worlds.py "$WORK/train" "$WORK/train320"
    [ -f "$WORK/refresh/model.onnx" ] || $FL adapt "$WORK/train320" --base "$BASE" --epochs "$REFRESH_EPOCHS" \
        --holdout 0.1 --threads 2 --thin-weight "$THIN_WEIGHT" --poles "$POLES" \
        --overhangs "$OVERHANGS" "$GUARD_FLAG" --out "$WORK/refresh"
    CANDIDATE="$WORK/refresh/model.onnx"
    HELD="$WORK/train320"
fi
# selection: the held-out training worlds, weak labels only (ground truth never selects); since round 10
# on the column rays the map is built from, not meanIoU alone (benchmarks/select_model.py)
$PY benchmarks/compare_models_val.py "$WORK/train" "$HELD" "$BASE" "$CANDIDATE" --json-out "$WORK/selection.json"
if ! $PY benchmarks/select_model.py "$WORK/selection.json" "$BASE" "$CANDIDATE"; then
    if [ "${FORCE:-0}" = 1 ]; then
        # round 19: the column rule is a stand-in for driving; its candidate failed the false-near guard
        # by 1.3 points and was kept by a driving check on 48 train-split worlds (model card)
        echo "the candidate fails the column rule; FORCE=1 keeps it (decide by driving on train-split worlds)" >&2
    else
        echo "the candidate does not beat its base on the held-out worlds' weak labels: bundled model unchanged" >&2
        exit 1
    fi
fi
$FL evaluate "$CANDIDATE" "$WORK/test" --against gt --json > "$WORK/test_metrics.json"
if [ "${FROM_SCRATCH:-0}" = 1 ]; then
    $FL export "$WORK/run" --out src/floorline/assets/default_model.onnx --force
else
    cp "$CANDIDATE" src/floorline/assets/default_model.onnx
fi
echo "exported src/floorline/assets/default_model.onnx; selection in $WORK/selection.json, test metrics in $WORK/test_metrics.json"
