Collections:
- Name: SIKR
  README: README.md
  Paper:
    Title: 'AlphaPose: Whole-Body Regional Multi-Person Pose Estimation and Tracking in Real-Time'
    URL: https://arxiv.org/abs/2211.03375
- Name: SimpleBaseline2D
  README: README.md
  Paper:
    Title: Simple baselines for human pose estimation and tracking
    URL: http://openaccess.thecvf.com/content_ECCV_2018/html/Bin_Xiao_Simple_Baselines_for_ECCV_2018_paper.html
Models:
- Name: sikr_fastpose-r50_1xb76-120e_coco-256x192
  Config: configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py
  In Collection: SIKR
  Metadata:
    Architecture:
    - FastPoseResNet
    - DUCNeck
    - SIKRHead
    Training Data: CocoDataset data/coco/annotations/person_keypoints_train2017.json
    Epochs: 120
    Batch Size: 76
    Parameters: 40577745
    FLOPs: 5909921792
    FLOPs Input: 1x3x256x192
  Paper Results:
  - Task: Skeleton-based Action Recognition
    Dataset: ARID-5
    Metrics:
      Top 1 Accuracy: 42.63
    Source: 'the paper: ST-GCN top-1 with M_b (trained on COCO) poses'
- Name: sikr_fastpose-r50_1xb76-240e_coco-night-256x192
  Config: configs/pose/sikr_fastpose-r50_1xb76-240e_coco-night-256x192.py
  In Collection: SIKR
  Metadata:
    Architecture:
    - FastPoseResNet
    - DUCNeck
    - SIKRHead
    Training Data: CocoNightDataset data/coco/annotations/person_keypoints_train2017.json (mode='both')
    Epochs: 240
    Batch Size: 76
    Parameters: 40577745
    FLOPs: 5909921792
    FLOPs Input: 1x3x256x192
  Paper Results:
  - Task: Skeleton-based Action Recognition
    Dataset: ARID-5
    Metrics:
      Top 1 Accuracy: 44.05
    Source: 'the paper: ST-GCN top-1 with M_a (trained on COCO and its night twin) poses'
- Name: td-hm_res18_toy-128x96
  Config: configs/pose/td-hm_res18_toy-128x96.py
  In Collection: SimpleBaseline2D
  Metadata:
    Architecture:
    - ResNet
    - HeatmapHead
    Training Data: Toy world train (toy-world, procedural)
    Epochs: 12
    Batch Size: 32
    Parameters: 12752337
    FLOPs: 522780672
    FLOPs Input: 1x3x128x96
  Results:
  - Task: Body 2D Keypoint
    Dataset: Toy world val (toy-world)
    Metrics:
      AP: 0.0919
      AP .5: 0.3885
      AP .75: 0.0067
      AP (M): 0.1413
      AP (L): 0.0453
      AR: 0.1671
      AR .5: 0.5411
      AR .75: 0.0435
      AR (M): 0.1644
      AR (L): 0.1923
  Weights: work_dirs/zoo/td-hm_res18_toy-128x96_20261215-e1cc52e5.pth
  Weights SHA256: e1cc52e527fc04266b037fd2207717ecd466bc2668b178ec347925f6a1c707f0
