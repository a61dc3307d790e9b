"""The ROS 2 social node's run: its settings checked, its stream built, a bag or the live topic
through :class:`~.ros2_node.SocialNode`.

``tools/ros2/social_node.py`` is argparse over :func:`run_social_node`;
``args`` here is the namespace of
:func:`lowlight_mm.social.node_params.node_settings` (every name of
:data:`~lowlight_mm.social.node_params.PARAMS`). Errors name the parameter
as the parameters file spells it (``det_config``).
"""
import os.path as osp

from ..social.bag_reader import BagReader
from ..social.costmap import GridSpec
from ..social.ros2_msgs import CAMERA_INFO_TYPE, COMPRESSED_TYPE, IMAGE_TYPE
from ..social.subscriber import ImageSubscriber
from ..utils.cli import CLIError
from .ros2_node import SocialNode, describe_inputs_live, run_bag, run_live
from .stream_setup import build_stream, check_model_options, param_name

__all__ = ['check_settings', 'build_node_stream', 'input_topics', 'run_social_node']


def check_settings(args) -> None:
    """Refuse missing or contradictory settings before any model is built."""
    if not args.pose_config or not args.pose_checkpoint:
        raise CLIError('pose_config and pose_checkpoint are required')
    check_model_options(args, param_name)
    if args.camera_height is None or args.camera_pitch is None:
        raise CLIError('camera_height and camera_pitch are required: floor positions from an '
                       'assumed camera would be wrong without saying so')
    if not args.camera_intrinsics and not args.camera_info_topic:
        raise CLIError('give camera_intrinsics FX FY CX CY or a camera_info_topic')
    if not args.output_bag and not args.publish:
        raise CLIError('give output_bag, publish true, or both')
    if args.image_type not in ('raw', 'compressed'):
        raise CLIError(f"image_type must be 'raw' or 'compressed', got {args.image_type!r}")
    if args.input_bag and not osp.exists(args.input_bag):
        raise CLIError(f'input_bag {args.input_bag}: no such bag')
    if args.output_bag and osp.exists(args.output_bag):  # before the models load
        raise CLIError(f'{args.output_bag}: the output bag exists already; give a new path '
                       '(ros2 bag record refuses it too)')
    if args.threads < 1 or args.costmap_every < 1 or args.full_every < 1:
        raise CLIError('threads, costmap_every and full_every must be >= 1')


def build_node_stream(args):
    """The ActionStream of the settings, built as video_actions.py builds it: with boxes, the
    video id is ``video_id``, else the input bag's stem (a live topic needs ``video_id``);
    with a detector, ``merge_iou`` or the schedule's default
    (:func:`~.stream_setup.video_id_of`, :func:`~.stream_setup.schedule_of`)."""
    return build_stream(args, source=args.input_bag or None, flag=param_name)[0]


def input_topics(args):
    """(image type, ``[(topic, type, QoS or source in words)]``) of the inputs; a bag's
    topics are checked here, before the models load."""
    if not args.input_bag:
        in_type = IMAGE_TYPE if args.image_type == 'raw' else COMPRESSED_TYPE
        return in_type, describe_inputs_live(args.image_topic, in_type,
                                             args.camera_info_topic or None)
    reader = BagReader(args.input_bag)
    in_type = reader.topic_type(args.image_topic, (IMAGE_TYPE, COMPRESSED_TYPE))
    inputs = [(args.image_topic, in_type, f'from bag {args.input_bag}, every frame in '
                                          'stamp order')]
    if args.camera_info_topic:
        inputs.append((args.camera_info_topic,
                       reader.topic_type(args.camera_info_topic, (CAMERA_INFO_TYPE,)),
                       f'from bag {args.input_bag}'))
    return in_type, inputs


def _print_topics(rows, verb):
    for topic, ty, qos in rows:
        print(f'social_node: {verb} {topic} [{ty}] QoS: {qos}', flush=True)


def _node(args, stream) -> SocialNode:
    return SocialNode(stream, GridSpec.from_extent(*args.grid), camera_height=args.camera_height,
                      camera_pitch=args.camera_pitch, intrinsics=args.camera_intrinsics,
                      out_bag=args.output_bag or None, publish=args.publish,
                      grid_topic=args.grid_topic, people_topic=args.people_topic or None,
                      domain_id=args.domain_id, loopback=args.loopback, frame_id=args.frame_id,
                      every=args.costmap_every, full_every=args.full_every,
                      jsonl=args.out_jsonl or None)


def _replay(args, node):
    res = run_bag(node, args.input_bag, args.image_topic, args.camera_info_topic or None,
                  args.max_frames or None)
    print(f"social_node: {res['frames']} of {res['messages']} frames processed in stamp "
          f"order; {res['out_of_order']} with non-monotonic stamps; "
          f"{node.stats['maps']} maps" + ('; interrupted' if res['interrupted'] else ''),
          flush=True)


def _listen(args, node, sub):
    res = run_live(node, sub, args.max_frames or None, args.duration or None,
                   args.no_frame_warn_s)
    print(f"social_node: {res['frames']} frames processed, {res['dropped']} dropped "
          f"(a newer frame came first), {res['stale']} stale stamps skipped, "
          f"{res['received']} received in {res['seconds']:.1f} s; "
          f"{node.stats['maps']} maps" + ('; interrupted' if res['interrupted'] else ''),
          flush=True)


def run_social_node(args) -> int:
    """The whole ``social_node.py`` run of its settings; the exit code (0)."""
    check_settings(args)
    in_type, inputs = input_topics(args)
    node = _node(args, build_node_stream(args))
    sub, failed = None, False
    try:
        _print_topics(inputs, 'subscribes' if not args.input_bag else 'reads')
        outs = node.output_topics()
        if args.publish:
            _print_topics(outs, 'publishes')
        if args.output_bag:
            _print_topics(outs, f'records into {args.output_bag}:')
        if args.input_bag:
            _replay(args, node)
        else:
            sub = ImageSubscriber(args.image_topic, in_type, args.camera_info_topic or None,
                                  args.domain_id, args.loopback)
            _listen(args, node, sub)
        if node.stats['no_camera']:
            print(f"social_node: {node.stats['no_camera']} frame(s) before the first "
                  f'CameraInfo had no costmap', flush=True)
    except KeyboardInterrupt:
        print('social_node: interrupted', flush=True)
    except BaseException:
        # bad input mid-run (an encoding, a corrupt message): no output bag that looks
        # finished; the JSONL keeps the frames before it, one whole line each
        failed = True
        raise
    finally:
        if sub is not None:
            sub.close()
        node.close(abort=failed)
    return 0
