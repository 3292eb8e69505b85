#!/usr/bin/env bash
# Rebuild the bundled default model (src/floorline/assets/default_model.onnx) with floorline's own
# commands, on a 2-core CPU in well under 2 hours (measured: see src/floorline/assets/MODEL_CARD.md).
# Usage: scripts/train_default_model.sh [WORK_DIR]   (default: data/default-model)
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${1:-data/default-model}
FL=.venv/bin/floorline
EPOCHS=${EPOCHS:-16}
mkdir -p "$WORK"
# 400 generated training worlds (train split: its own textures, colours and object kinds; office, home,
# corridor and field in turn; per-world texture variants, texture roles swapped, distractors and floor
# decals), 10 frames each;
# many worlds with few frames each: every world draws its own texture tints, layouts and lighting
[ -f "$WORK/train/frames.jsonl" ] || $FL collect --generate 400 --style office,home,corridor,field --seed 5000 --frames-per-world 10 \
    --split train --out "$WORK/train"
# 10 unseen test-split worlds for the model card's figures (never used for training or selection)
[ -f "$WORK/test/frames.jsonl" ] || $FL collect --generate 10 --style mixed --seed 1000 --frames-per-world 20 \
    --split test --out "$WORK/test"
# weak labels only; validation = held-out training worlds (weak labels); best epoch by validation mIoU
$FL train "$WORK/train" --model fast --epochs "$EPOCHS" --batch-size 16 --threads 2 --out "$WORK/run"
$FL evaluate "$WORK/run" "$WORK/test" --against gt --json > "$WORK/test_metrics.json"
$FL export "$WORK/run" --out src/floorline/assets/default_model.onnx
echo "exported src/floorline/assets/default_model.onnx; test metrics in $WORK/test_metrics.json"
