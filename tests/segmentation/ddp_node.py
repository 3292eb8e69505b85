"""A training process for the multi-node test, launched by torchrun: ``floorline train``'s settings,
plus a node that is lost (its process exits at once) after a given epoch.

    torchrun ... ddp_node.py DATASET OUT EPOCHS LOSE_RANK LOSE_AFTER_EPOCH
"""

from __future__ import annotations

import os
import sys

from floorline.segmentation.data import AugmentConfig
from floorline.segmentation.train import TrainConfig, train

# the same run as: floorline train DATASET --model fast --width 0.25 --input-size 64x48 --epochs E
#                  --batch-size 2 --threads 1 --out OUT
dataset, out, epochs, lose_rank, lose_after = sys.argv[1], sys.argv[2], *map(int, sys.argv[3:6])
config = TrainConfig(model="fast", width=0.25, input_size=(64, 48), epochs=epochs, batch_size=2, threads=1,
                     augment=AugmentConfig())  # fmt: skip


def lose_node(record: dict) -> None:
    if int(os.environ["RANK"]) == lose_rank and record["epoch"] == lose_after:
        os._exit(1)  # no cleanup, no goodbye to the process group: as when a machine goes down


train(dataset, out, config, progress=False, on_epoch=lose_node)
