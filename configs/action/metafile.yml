Collections:
- Name: STGCN
  README: README.md
  Paper:
    Title: Spatial Temporal Graph Convolutional Networks for Skeleton-Based Action Recognition
    URL: https://arxiv.org/abs/1801.07455
Models:
- Name: stgcn_toy5-keypoint-2d
  Config: configs/action/stgcn_toy5-keypoint-2d.py
  In Collection: STGCN
  Metadata:
    Architecture:
    - STGCN
    - GCNHead
    Training Data: Toy action clips train (toy-world, procedural)
    Epochs: 6
    Batch Size: 16
    Parameters: 3074569
    FLOPs: 1834626736
    FLOPs Input: 1x1x2x48x17x3
  Results:
  - Task: Skeleton-based Action Recognition
    Dataset: Toy action clips val (toy-world)
    Metrics:
      top1: 0.94
      top5: 1.0
      mean1: 0.94
  Weights: work_dirs/zoo/stgcn_toy5-keypoint-2d_20261215-685b6991.pth
  Weights SHA256: 685b6991554853b79082e8ffde0fb51ad17e94692f1c3f7ed03e812004d44bfc
