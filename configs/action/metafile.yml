Collections:
- Name: STGCN
  README: README.md
  Paper:
    Title: Spatial Temporal Graph Convolutional Networks for Skeleton-Based Action Recognition
    URL: https://arxiv.org/abs/1801.07455
Models:
- Name: stgcn_toy5-lit-keypoint-2d
  Config: configs/action/stgcn_toy5-lit-keypoint-2d.py
  In Collection: STGCN
  Metadata:
    Architecture:
    - STGCN
    - GCNHead
    Training Data: Toy action clips, well lit, the zoo M_b's poses (toy-world)
    Epochs: 8
    Batch Size: 16
    Parameters: 130989
    FLOPs: 40961720
    FLOPs Input: 1x1x2x24x17x3
    Training Resources: 1 CPU thread, 8 epochs in 35 s wall, on the poses of sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96;
      `python tools/demo/run_demo.py --train --recipe zoo --work-dir work_dirs/zoo_train5x`, then `publish_model.py`
      into checkpoints/ (docs/demo.md, "The model zoo's models")
  Results:
  - Task: Skeleton-based Action Recognition
    Dataset: Toy action clips, well lit, val (toy-world)
    Metrics:
      top1: 1.0
      top5: 1.0
      mean1: 1.0
  Weights: checkpoints/stgcn_toy5-lit-keypoint-2d_20261223-7c719443.pth
  Weights SHA256: 7c7194434e445af00628ae2a1b6fe95d1b913733ae76ccb5c96a1db430390b90
