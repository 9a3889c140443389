"""``./wave play``, ``./wave record`` and ``./wave info``."""

from __future__ import annotations

import argparse
import sys

from wave_perception.bag.bagio import bag_topics, open_bag
from wave_perception.ros.node import run_node


def _run(make_node, run=None) -> int:
    return run_node(make_node, args=[], run=run, reraise=True)


def play_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog='wave play',
        description='Publish a rosbag2 bag (MCAP or sqlite3) '
        'with its recorded timing, each topic with its type and QoS, and /clock.',
    )
    parser.add_argument('bag', help='bag file (.mcap, .db3) or rosbag2 directory')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    parser.add_argument('--loop', action='store_true', help='play again from the start when the bag ends')
    parser.add_argument(
        '--restamp-loops',
        action='store_true',
        help='with --loop, move header stamps forward each pass (as if the recording went on)',
    )
    parser.add_argument('--start', type=float, default=0.0, help='skip this many seconds of the bag')
    parser.add_argument('--duration', type=float, default=0.0, help='play this many seconds (default: all)')
    parser.add_argument('--topics', nargs='+', default=[], help='only these topics')
    parser.add_argument('--no-clock', action='store_true', help='do not publish /clock')
    parser.add_argument(
        '--wait-for-subscribers',
        type=float,
        default=0.0,
        metavar='S',
        help='wait up to S seconds until every topic has a subscriber',
    )
    args = parser.parse_args(argv)
    from rclpy.parameter import Parameter

    from wave_perception.bag.bag_player_node import BagPlayerNode

    overrides = [
        Parameter('bag', value=args.bag),
        Parameter('rate', value=float(args.rate)),
        Parameter('loop', value=args.loop),
        Parameter('start', value=float(args.start)),
        Parameter('restamp_loops', value=args.restamp_loops),
        Parameter('duration', value=float(args.duration)),
        Parameter('topics', value=args.topics or ['']),
        Parameter('publish_clock', value=not args.no_clock),
        Parameter('wait_for_subscribers', value=float(args.wait_for_subscribers)),
    ]
    return _run(lambda: BagPlayerNode(parameter_overrides=overrides), lambda node: node.play())


def record_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog='wave record',
        description='Record live topics into a rosbag2 MCAP bag with message definitions embedded. Stop with Ctrl-C.',
    )
    parser.add_argument('output', help='bag directory to create (a trailing .mcap is dropped)')
    parser.add_argument('topics', nargs='*', help='topics to record (default: every topic)')
    parser.add_argument('--exclude', nargs='+', default=[], help='topics not to record')
    parser.add_argument('--duration', type=float, default=0.0, help='stop after this many seconds')
    args = parser.parse_args(argv)
    from rclpy.parameter import Parameter

    from wave_perception.bag.bag_recorder_node import BagRecorderNode

    overrides = [
        Parameter('output', value=args.output),
        Parameter('topics', value=args.topics or ['']),
        Parameter('exclude', value=args.exclude or ['']),
        Parameter('max_duration', value=float(args.duration)),
    ]
    return _run(lambda: BagRecorderNode(parameter_overrides=overrides))


def info_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog='wave info', description='List the topics of a bag.')
    parser.add_argument('bag')
    args = parser.parse_args(argv)
    reader = open_bag(args.bag)
    topics = bag_topics(reader)
    span = (reader.end_time - reader.start_time) / 1e9 if reader.message_count else 0.0
    print(f'{reader.path}: {reader.message_count} messages, {span:.2f} s, {len(topics)} topics')
    for t in topics.values():
        qos = (
            ', '.join(f'{q.reliability.name.lower()}/{q.durability.name.lower()}/depth {q.depth}' for q in t.qos)
            or 'no QoS recorded'
        )
        print(f'  {t.name:<36} {t.msgtype:<40} {t.count:>7}  {qos}')
    return 0


if __name__ == '__main__':
    sys.exit(play_main(sys.argv[1:]))
