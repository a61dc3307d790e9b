# tools/ros2/social_node.py's parameters, in the shape of a ROS 2 parameters file
# (the same file can be a launch file's `parameters=[...]`). Any flag overrides it:
#   python tools/ros2/social_node.py --params-file configs/social/social_node.yaml \
#       --input-bag night_run/ --output-bag night_run_social/
# Every name is checked against the node's list; an unknown one is an error.
social_node:
  ros__parameters:
    # input: live on DDS (input_bag empty) or every frame of a rosbag2
    image_topic: /camera/image_raw/compressed
    image_type: compressed                # raw: sensor_msgs/msg/Image; compressed: CompressedImage
    camera_info_topic: /camera/camera_info  # the intrinsics; or camera_intrinsics: [fx, fy, cx, cy]
    camera_height: 1.2                    # m above the floor (not in CameraInfo)
    camera_pitch: 0.3                     # rad down from horizontal
    input_bag: ''
    # output: live, and/or a new rosbag2 (output_bag: x.mcap or a folder)
    publish: true
    output_bag: ''
    grid_topic: /social_costmap           # + /social_costmap_updates, /social_costmap_people
    people_topic: /people                 # people_msgs/msg/People, what ProxemicLayer reads
    frame_id: odom                        # the floor frame the positions are in
    domain_id: 0                          # ROS_DOMAIN_ID
    loopback: false                       # true: nothing leaves 127.0.0.1
    grid: [0.0, -4.0, 8.0, 8.0, 0.05]     # x0, y0, size x, size y, resolution (m)
    costmap_every: 3
    full_every: 10
    out_jsonl: ''                         # the events, each with its image's stamp
    no_frame_warn_s: 5.0
    # models: a person detector of your own (the zoo has none), the zoo's night pose model
    # and ST-GCN (checkpoints/, see docs/model_zoo.md)
    det_config: mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py
    det_checkpoint: det.pth
    pose_config: configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96.py
    pose_checkpoint: checkpoints/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96_20261221-03e94c42.pth
    action_config: configs/action/stgcn_toy5-lit-keypoint-2d.py
    action_checkpoint: checkpoints/stgcn_toy5-lit-keypoint-2d_20261223-7c719443.pth
    labels: toy
    det_every: 5
    merge_iou: 0.3                        # a followed box gives way to a detection at this IoU or more
    window: 48
    stride: 8
    flip_test: false                      # true: twice the pose time
    backend: auto
    threads: 2
    device: cpu
