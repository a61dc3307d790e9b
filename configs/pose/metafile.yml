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
- Name: sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96
  Config: configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96.py
  In Collection: SIKR
  Metadata:
    Architecture:
    - FastPoseResNet
    - DUCNeck
    - SIKRHead
    Training Data: Toy world, rendered on the fly, day (toy-world)
    Iterations: 3250
    Batch Size: 32
    Parameters: 424037
    FLOPs: 87032448
    FLOPs Input: 1x3x128x96
    Training Resources: 1 CPU thread (2-core AMD EPYC, nothing else running), 3250 iterations x batch
      32 in 1357 s wall, M_b and M_a side by side; `python tools/demo/run_demo.py --train --recipe zoo
      --work-dir work_dirs/zoo_train5x`, then `publish_model.py` into checkpoints/ (docs/demo.md, "The
      model zoo's models")
  Results:
  - Task: Body 2D Keypoint
    Dataset: Toy world val (toy-world)
    Metrics:
      AP: 0.5316
      AP .5: 0.7497
      AP .75: 0.5427
      AP (M): 0.6266
      AP (L): 0.3232
      AR: 0.6308
      AR .5: 0.8095
      AR .75: 0.6541
      AR (M): 0.6413
      AR (L): 0.6471
  - Task: Body 2D Keypoint
    Dataset: Toy world val, night twin (toy-world)
    Metrics:
      AP: 0.1887
      AP .5: 0.3579
      AP .75: 0.1631
      AP (M): 0.2825
      AP (L): 0.0641
      AR: 0.2817
      AR .5: 0.4536
      AR .75: 0.2732
      AR (M): 0.2933
      AR (L): 0.2431
  Weights: checkpoints/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96_20261221-f5aba87f.pth
  Weights SHA256: f5aba87f1508d59a5db52573a9e2d114b7bfeb3d129f3d55f6ae6f28d2195db1
- Name: sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96
  Config: configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96.py
  In Collection: SIKR
  Metadata:
    Architecture:
    - FastPoseResNet
    - DUCNeck
    - SIKRHead
    Training Data: Toy world, rendered on the fly, day and night ('arid15-fixed' ISP preset, the fixed ranges 'arid15' had then) (toy-world)
    Iterations: 3250
    Batch Size: 32
    Parameters: 424037
    FLOPs: 87032448
    FLOPs Input: 1x3x128x96
    Training Resources: 1 CPU thread (2-core AMD EPYC, nothing else running), 3250 iterations x batch
      32 in 1351 s wall, M_b and M_a side by side; `python tools/demo/run_demo.py --train --recipe zoo
      --work-dir work_dirs/zoo_train5x`, then `publish_model.py` into checkpoints/ (docs/demo.md, "The
      model zoo's models")
  Results:
  - Task: Body 2D Keypoint
    Dataset: Toy world val (toy-world)
    Metrics:
      AP: 0.3536
      AP .5: 0.5649
      AP .75: 0.3804
      AP (M): 0.4444
      AP (L): 0.16
      AR: 0.4642
      AR .5: 0.6742
      AR .75: 0.5038
      AR (M): 0.4713
      AR (L): 0.4804
  - Task: Body 2D Keypoint
    Dataset: Toy world val, night twin (toy-world)
    Metrics:
      AP: 0.2595
      AP .5: 0.4974
      AP .75: 0.2374
      AP (M): 0.3486
      AP (L): 0.1283
      AR: 0.3697
      AR .5: 0.6115
      AR .75: 0.3709
      AR (M): 0.3692
      AR (L): 0.4235
  Weights: checkpoints/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96_20261221-03e94c42.pth
  Weights SHA256: 03e94c429e8c1a26eed2de25df71c96e78e28bd0f45a905843d36fbcf437ec5a
