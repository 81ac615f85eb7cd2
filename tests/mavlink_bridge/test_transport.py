"""Device strings, UdpLink on loopback, MemoryLink."""

from __future__ import annotations

import socket
import time

import pytest

from mavlink_bridge.transport import (
    MAX_PEERS,
    Device,
    MemoryLink,
    TransportError,
    UdpLink,
    is_loopback,
    parse_device,
)
from plant.errors import ConfigError


def test_parse_device() -> None:
    assert parse_device("udpout:127.0.0.1:14550") == Device("udpout", "127.0.0.1", 14550)
    assert parse_device(" udpin:localhost:0 ") == Device("udpin", "localhost", 0)
    assert str(parse_device("udpin:127.0.0.1:14540")) == "udpin:127.0.0.1:14540"
    # MAVSDK's forms: udpin://, udpout://, and udp:// (listen; no host: every interface)
    assert parse_device("udpin://127.0.0.1:14560") == Device("udpin", "127.0.0.1", 14560)
    assert parse_device("udpout://127.0.0.1:14550") == Device("udpout", "127.0.0.1", 14550)
    assert parse_device("udp://:14540") == Device("udpin", "0.0.0.0", 14540)
    assert parse_device("udp://127.0.0.1:14540") == Device("udpin", "127.0.0.1", 14540)
    for bad in ("udp:127.0.0.1:1", "udpout:127.0.0.1", "udpout::1", "udpout:127.0.0.1:x",
                "udpout:127.0.0.1:70000", "udpout:127.0.0.1:0", "tcp:127.0.0.1:5760", "tcp://127.0.0.1:5760",
                "serial:///dev/ttyUSB0", "udpin://127.0.0.1", "udpout://:14550"):
        with pytest.raises(ConfigError, match=r"expected one of|out of range|not an integer"):
            parse_device(bad)
    with pytest.raises(ConfigError, match=r"expected one of udpin:HOST:PORT, udpout:HOST:PORT, udpin://"):
        parse_device("udpin://127.0.0.1")


def test_loopback_only_by_default() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("127.1.2.3") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2") and not is_loopback("example.com")
    with pytest.raises(ConfigError, match="loopback"):
        UdpLink("udpin:0.0.0.0:0")
    with pytest.raises(ConfigError, match="loopback"):
        UdpLink("udpout:192.0.2.1:14550")


def _udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    return s


def _recv_within(link: UdpLink, seconds: float = 2.0) -> list[tuple[bytes, tuple[str, int]]]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        got = link.recv()
        if got:
            return got
        time.sleep(0.001)
    return []


def test_udpin_binds_and_replies_to_the_sender() -> None:
    with UdpLink("udpin:127.0.0.1:0") as link:
        assert link.recv() == []  # non-blocking
        link.send(b"nobody")  # no peer yet: dropped and counted
        assert link.stats().no_peer == 1
        peer = _udp_socket()
        try:
            peer.sendto(b"hello", link.local_addr)
            got = _recv_within(link)
            assert got == [(b"hello", peer.getsockname())]
            link.send(b"unheard")  # a datagram alone does not make a peer
            assert link.peers() == [] and link.stats().no_peer == 2
            assert link.learn_peer(peer.getsockname())  # the bridge found a valid frame in it
            link.send(b"reply")  # to every known peer
            assert peer.recvfrom(100) == (b"reply", link.local_addr)
            s = link.stats()
            assert (s.datagrams_in, s.datagrams_out, s.bytes_in, s.bytes_out, s.errors) == (1, 1, 5, 5, 0)
        finally:
            peer.close()


def test_udpout_sends_to_its_target_and_to_whoever_speaks() -> None:
    target, other = _udp_socket(), _udp_socket()
    try:
        with UdpLink(f"udpout:127.0.0.1:{target.getsockname()[1]}") as link:
            link.send(b"hb")
            data, src = target.recvfrom(100)
            assert data == b"hb" and src == link.local_addr
            other.sendto(b"cmd", link.local_addr)
            assert _recv_within(link) == [(b"cmd", other.getsockname())]
            link.learn_peer(other.getsockname())
            link.send(b"all")
            assert target.recvfrom(100)[0] == b"all" and other.recvfrom(100)[0] == b"all"
            link.send(b"one", other.getsockname())
            assert other.recvfrom(100)[0] == b"one"
    finally:
        target.close()
        other.close()


def test_sending_to_nobody_never_raises() -> None:
    # No ground station listening (the usual start-up case): sends and receives go on
    # quietly; an ICMP port-unreachable, where the OS reports one, is counted apart from errors.
    free = _udp_socket()
    port = free.getsockname()[1]
    free.close()
    with UdpLink(f"udpout:127.0.0.1:{port}") as link:
        for _ in range(5):
            link.send(b"x")
            assert link.recv() == []
            time.sleep(0.002)
        s = link.stats()
        assert s.errors == 0 and s.datagrams_out + s.unreachable >= 5


def test_recv_is_bounded() -> None:
    with UdpLink("udpin:127.0.0.1:0") as link:
        peer = _udp_socket()
        try:
            for i in range(10):
                peer.sendto(bytes([i]), link.local_addr)
            time.sleep(0.05)
            assert len(link.recv(max_datagrams=4)) == 4
            assert len(link.recv(max_datagrams=100)) == 6
        finally:
            peer.close()


def test_close_is_idempotent_and_silences_the_link() -> None:
    link = UdpLink("udpin:127.0.0.1:0")
    link.close()
    link.close()
    assert link.recv() == []
    link.send(b"x", ("127.0.0.1", 9))


def test_port_in_use_is_a_transport_error() -> None:
    # A second instance on the same udpin port must fail loudly, not share its datagrams.
    with UdpLink("udpin:127.0.0.1:0") as first:
        with pytest.raises(TransportError, match="cannot open"):
            UdpLink(f"udpin:127.0.0.1:{first.local_addr[1]}")


def test_memory_link_learns_peers_like_udp() -> None:
    link = MemoryLink("m")
    link.send(b"x")
    assert link.stats().no_peer == 1 and link.take() == []
    link.deliver(b"a", ("127.0.0.1", 1))
    link.deliver(b"b", ("127.0.0.1", 2))
    assert link.recv(max_datagrams=1) == [(b"a", ("127.0.0.1", 1))]
    assert link.recv() == [(b"b", ("127.0.0.1", 2))]
    assert link.peers() == []  # learned from valid frames only (the bridge calls learn_peer)
    link.learn_peer(("127.0.0.1", 1))
    link.learn_peer(("127.0.0.1", 2))
    link.send(b"all")
    link.send(b"one", ("127.0.0.1", 2))
    assert link.take() == [(b"all", ("127.0.0.1", 1)), (b"all", ("127.0.0.1", 2)), (b"one", ("127.0.0.1", 2))]
    for port in range(3, 3 + MAX_PEERS):
        link.learn_peer(("127.0.0.1", port))
    # Full of live peers: newcomers are refused, nobody is evicted (tests/mavlink_bridge/test_peers.py).
    assert len(link.peers()) == MAX_PEERS and ("127.0.0.1", 1) in link.peers()
    assert link.stats().peers_refused == 2
    with_default = MemoryLink("d", default_peer=("127.0.0.1", 14550))
    with_default.send(b"hb")
    assert with_default.take() == [(b"hb", ("127.0.0.1", 14550))]
