Collections:
- Name: STGCN
  README: README.md
  Paper:
    Title: Spatial Temporal Graph Convolutional Networks for Skeleton-Based Action Recognition
    URL: https://arxiv.org/abs/1801.07455
Models: []
