"""./wave run --foxglove: a WebSocket client sees the graph's channels advertised and messages arrive."""

from __future__ import annotations

import json
import socket
import subprocess
import time

import websocket
from wavetest import ROOT

#: channels whose messages must reach the client
WANTED = ('/stereo/left/image_raw', '/stereo/disparity', '/horizon', '/imu/data', '/foxglove/overlay')


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _connect(port: int, deadline: float) -> websocket.WebSocket:
    while True:
        try:
            return websocket.create_connection(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1'], timeout=3)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)


def test_foxglove_channels_advertised_and_messages_arrive(tmp_path):
    port = _free_tcp_port()
    # rate 0.25 (12 s of replay): at 0.5, as the first test of a fresh clone (cold start), once no
    # /imu/data message reached the client before the bag ended (the other topics did); the SDK's
    # refused subscriptions (see below), found later, may have been the cause
    run = subprocess.Popen(
        [
            str(ROOT / 'wave'),
            'run',
            '--bag',
            str(ROOT / 'bags' / 'sea'),
            '--out',
            str(tmp_path / 'out'),
            '--foxglove',
            str(port),
            '--rate',
            '0.25',
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    channels: dict[int, dict] = {}
    received: dict[str, int] = {}
    server_info = None
    subscriptions: dict[int, int] = {}  # subscription id -> channel id
    subscribed_at: dict[int, float] = {}  # channel id -> when last subscribed

    def subscribe(ws, channel_ids) -> None:
        subs = {len(subscriptions) + k: cid for k, cid in enumerate(channel_ids)}
        subscriptions.update(subs)
        subscribed_at.update({cid: time.monotonic() for cid in channel_ids})
        ws.send(
            json.dumps(
                {'op': 'subscribe', 'subscriptions': [{'id': sid, 'channelId': cid} for sid, cid in subs.items()]}
            )
        )

    try:
        ws = _connect(port, time.monotonic() + 45)
        end = time.monotonic() + 45
        while time.monotonic() < end and not all(received.get(t) for t in WANTED):
            # the SDK (0.30) refuses, now and then, a subscription sent the moment its channel is
            # advertised ("unknown channel"); a client that hears nothing on a channel asks again
            silent = [
                cid
                for cid, c in channels.items()
                if c['topic'] in WANTED and not received.get(c['topic']) and time.monotonic() - subscribed_at[cid] > 2.0
            ]
            if silent:
                subscribe(ws, silent)
            try:
                opcode, data = ws.recv_data()
            except websocket.WebSocketTimeoutException:
                continue  # nodes still starting
            except websocket.WebSocketConnectionClosedException:
                break
            if opcode == websocket.ABNF.OPCODE_TEXT:
                msg = json.loads(data)
                if msg['op'] == 'serverInfo':
                    server_info = msg
                elif msg['op'] == 'advertise':
                    fresh = [c for c in msg['channels'] if c['id'] not in channels]
                    channels.update({c['id']: c for c in fresh})
                    subscribe(ws, [c['id'] for c in fresh])
            elif opcode == websocket.ABNF.OPCODE_BINARY and data[0] == 1:  # message data
                sub = int.from_bytes(data[1:5], 'little')
                topic = channels[subscriptions[sub]]['topic']
                received[topic] = received.get(topic, 0) + 1
        ws.close()
    finally:
        run.wait(timeout=60)
    assert run.returncode == 0, run.stderr.read()
    assert server_info is not None
    topics = {c['topic']: c for c in channels.values()}
    for topic in (
        '/stereo/left/image_raw',
        '/stereo/disparity',
        '/stereo/confidence',
        '/horizon',
        '/imu/data',
        '/foxglove/overlay',
        '/foxglove/disparity_color',
    ):
        assert topic in topics, sorted(topics)
    assert topics['/stereo/disparity']['schemaName'] == 'stereo_msgs/msg/DisparityImage'
    assert topics['/stereo/disparity']['encoding'] == 'cdr'
    assert 'MSG: std_msgs/Header' in topics['/horizon']['schema']  # full ros2msg text for decoding
    for topic in WANTED:
        assert received.get(topic, 0) > 0, received
